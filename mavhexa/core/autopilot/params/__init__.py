"""The autopilot's parameters, in four parts:

- :mod:`~mavhexa.core.autopilot.params.tree`: the :class:`Tree` every parameter names, the flight
  core's :class:`~mavhexa.core.params.Config` plus the autopilot's own :class:`AutopilotSettings`;
- :mod:`~mavhexa.core.autopilot.params.table`: the definition table, name <-> field, and the
  :class:`ParamRegistry` that gets and validates (:class:`ParamError`);
- :mod:`~mavhexa.core.autopilot.params.protocol`: :class:`ParamService`, the PARAM_* protocol;
- :mod:`~mavhexa.core.autopilot.params.doc`: the table of docs/mavlink.md
  (``mavhexa --param-table``).

Reading and writing parameter files is the shell's (:mod:`mavhexa.shell.paramfile`), and so is
reading a TOML configuration (:mod:`mavhexa.shell.configfile`).
"""

from mavhexa.core.autopilot.params.doc import markdown_table
from mavhexa.core.autopilot.params.protocol import ParamService
from mavhexa.core.autopilot.params.table import DEFINITIONS, ParamDef, ParamError, ParamRegistry, define
from mavhexa.core.autopilot.params.tree import AutopilotSettings, SimFaults, Tree, vehicle_config

__all__ = ["DEFINITIONS", "AutopilotSettings", "ParamDef", "ParamError", "ParamRegistry", "ParamService",
           "SimFaults", "Tree", "define", "markdown_table", "vehicle_config"]
