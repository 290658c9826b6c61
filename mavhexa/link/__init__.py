"""The link shell: the data path of a vehicle and its peers (``session``), MAVLink framing
(``codec``), signing (``signing``), UDP endpoints (``udp``), tlog files (``tlog``) and the
parameter file (``paramfile``)."""
