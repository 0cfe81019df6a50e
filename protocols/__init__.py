"""Wire protocols spoken by real hardware, as pure codecs (no sockets, no threads, no project node).

Both a driver backend and an emulator of the same hardware import them, so neither hardware face needs
the other: ``protocols.rtde`` is Universal Robots' Real-Time Data Exchange; ``protocols.puma`` the
Ridgeback's Puma motor drivers on CAN; ``protocols.slcan`` and ``protocols.socketcand`` the two ASCII
transports of CAN frames (``protocols.can_frame``) python-can speaks over TCP; ``protocols.vrpn`` the VRPN
tracker protocol motion-capture servers (Vicon Tracker, Motive) stream.
"""
