"""The project's exceptions, in one place.

Each is raised with a one-line message that names the offending value or file; the
command-line tools print it and exit with their documented code (never a traceback).

* :class:`ConfigError` -- a node's parameters or a configuration file are invalid (exit 2).
* :class:`ScenarioError` -- a scenario file or dict is malformed (exit 2).
* :class:`RunnerError` -- the SIL graph could not be started or did not complete (exit 3);
  :class:`GraphStopped` -- it was stopped by SIGINT or SIGTERM (exit 128 + signal).
* :class:`ReplayError` -- a recorded run lacks what a replay needs.

The bag errors stay next to their code for now: ``sub_autopilot.bagio.BagWriteError`` and
``DefinitionNotFound`` (writing) and ``sub_autopilot.analysis.bag.BagError`` and its
subclasses (reading).
"""

from __future__ import annotations

__all__ = ['SubAutopilotError', 'ConfigError', 'ScenarioError', 'RunnerError', 'GraphStopped', 'ReplayError']


class SubAutopilotError(Exception):
    """Base class of the project's own errors."""


class ConfigError(SubAutopilotError, ValueError):
    """Invalid node parameters or configuration (unknown name, wrong type, out of range)."""


class ScenarioError(SubAutopilotError, ValueError):
    """A scenario file or dict is malformed; the message names the file and the key."""


class RunnerError(SubAutopilotError, RuntimeError):
    """The graph could not be started or did not complete (the message names the node and its log)."""


class GraphStopped(RunnerError):
    """SIGINT or SIGTERM reached the runner: the whole graph was stopped (``signum`` holds the signal)."""

    def __init__(self, signum: int):
        import signal

        self.signum = int(signum)
        super().__init__(f'stopped by {signal.Signals(self.signum).name}: the graph was shut down')


class ReplayError(SubAutopilotError, ValueError):
    """The run does not carry what a replay needs (the message says what is missing)."""
