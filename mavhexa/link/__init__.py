"""The link shell: MAVLink framing (``codec``), UDP endpoints (``udp``) and tlog files (``tlog``)."""
