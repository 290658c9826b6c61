"""The link, pure: MAVLink framing (``codec``), signing (``signing``) and the data path of a
vehicle and its peers (``session``: bytes in, bytes out). The sockets and files that carry the
bytes are in :mod:`mavhexa.shell`."""
