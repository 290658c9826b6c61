"""The pure core: deterministic code, with time, randomness and bytes as arguments.

What may live here: code that reads no clock, opens no file or socket, starts no thread or event
loop, reads no environment variable and draws from no global random state
(``tests/test_core_purity.py`` checks every module). Its parts:

- ``flight``: the flight core, compiled by numba or run as plain Python (plant, mixer, laws,
  guidance, environment, one tick);
- ``vehicle`` and ``batch``: one vehicle, or N stepped in one call; ``fleet``: N autopilots
  whose vehicles step together;
- ``model``: the frame table, the rotors and motors, the environment's facade;
- ``params`` and ``frames``: the configuration, and the NED/FRD frames;
- ``autopilot``: the MAVLink vehicle (modes, commands, missions, parameters, telemetry,
  failsafes);
- ``link``: framing, signing and the peer session;
- ``dashboard``: the dashboard's frames and controls.
"""
