"""The autopilot's parameters, in four parts:

- :mod:`~mavhexa.autopilot.params.tree`: the :class:`Tree` every parameter names, the flight
  core's :class:`~mavhexa.params.Config` plus the autopilot's own :class:`AutopilotSettings`;
- :mod:`~mavhexa.autopilot.params.table`: the definition table, name <-> field, and the
  :class:`ParamRegistry` that gets and validates (:class:`ParamError`);
- :mod:`~mavhexa.autopilot.params.protocol`: :class:`ParamService`, the PARAM_* protocol;
- :mod:`~mavhexa.autopilot.params.doc`: the table of docs/mavlink.md
  (``python3 -m mavhexa.autopilot.params``).

Reading and writing parameter files is the shell's (:mod:`mavhexa.link.paramfile`), and so is
reading a TOML configuration (:mod:`mavhexa.configfile`).
"""

from mavhexa.autopilot.params.doc import markdown_table
from mavhexa.autopilot.params.protocol import ParamService
from mavhexa.autopilot.params.table import DEFINITIONS, ParamDef, ParamError, ParamRegistry, define
from mavhexa.autopilot.params.tree import AutopilotSettings, SimFaults, Tree

__all__ = ["DEFINITIONS", "AutopilotSettings", "ParamDef", "ParamError", "ParamRegistry", "ParamService",
           "SimFaults", "Tree", "define", "markdown_table"]
