"""The one base class of the project's input errors.

Every error caused by what a user gave (a robot, task or plan file, a command-line
value, a model that cannot be built) derives from ``InputError``; its message names
the field and the fix. The command line prints those as one line and exits 2;
anything else is a bug and keeps its traceback.
"""


class InputError(ValueError):
    """Bad input: the message names the field (or file) and the fix."""
