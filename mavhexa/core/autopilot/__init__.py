"""The MAVLink vehicle, pure: modes, commands, setpoints, parameters, telemetry, failsafes.

Nothing here reads a clock or touches a socket. :class:`~mavhexa.core.autopilot.autopilot.Autopilot`
takes decoded messages and simulation time steps and returns the messages to send.
"""
