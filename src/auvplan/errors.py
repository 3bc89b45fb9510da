"""The one exception family for a user's mistakes.

Every error caused by input a user controls (mission files, CLI arguments, arrays handed to
the MDP engine) is an :class:`AuvplanError`. Its message names the field or place that is
wrong and the offending value. The CLI prints the message without a traceback and exits 2.
This module imports nothing, so every layer (the domain-free engine included) may use it.
"""


class AuvplanError(ValueError):
    """A user error: the message says what is wrong and where."""
