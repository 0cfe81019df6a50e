"""Motion-capture system emulators (OptiTrack NatNet, VRPN) serving rigid bodies on loopback."""
