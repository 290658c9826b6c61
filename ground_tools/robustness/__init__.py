"""Robustness and security campaigns against mavhexa, with measured figures.

    python -m ground_tools.robustness [--json] [--full] [--only NAME ...]

- ``fuzz``: hostile datagrams (mutated MAVLink 1 and 2 frames, random bytes) through the real
  codec into a hovering vehicle, in process (:mod:`.corpus`, :mod:`.fuzz`);
- ``signing``: MAVLink 2 signing checks, signed, unsigned, wrong key, replayed (:mod:`.signing`);
- ``failsafes``: GCS loss, rotor failures, battery, fence, gusts, ground contact, in simulation
  time (:mod:`.failsafes`);
- ``kill9``: SIGKILL during parameter saves and tlog writes (:mod:`.killnine`);
- ``load``: a flood from a second process at rising rates, and 20 GCS links (:mod:`.load`);
- ``hostile``: one scenario per finding of a hostile review (SETUP_SIGNING, the peer table,
  FS_GCS and SYSID_MYGCS, warning floods, write failures, parameter files, the dashboard),
  against real vehicle processes (:mod:`.hostile`).

The default size fits CI (about 75 s on two cores); ``--full`` runs the bigger one (10^6 fuzz
datagrams, 30 s of flood at 20,000 messages/s). Every campaign talks only to 127.0.0.1 and
stops by itself.
"""
