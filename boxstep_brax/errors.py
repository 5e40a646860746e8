"""User-facing errors: the command line prints their message as one line and exits non-zero."""


class BoxstepError(ValueError):
  """Bad input from a user (a file, a spec, an argument): its message says what and where."""


class TaskSpecError(BoxstepError):
  """A task spec with impossible values."""


class PlanFileError(BoxstepError):
  """A plan file that cannot be read, or does not hold a valid plan."""
