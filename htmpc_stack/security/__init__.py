"""The secured bus: certificates per role (:mod:`.certs`), Zenoh's TLS blocks (:mod:`.tls`) and its access
control generated from the key registry (:mod:`.acl`). docs/SECURITY.md says what each protects."""
