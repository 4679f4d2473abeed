"""The one exception type that reaches the user as a one-line message.

Anything a user can get wrong (a file, a name, a parameter) raises ``UserInputError``
with a message that names the bad thing and what is allowed. The CLI prints it as
``deepgait: error: <message>`` and exits with status 2; every other exception is a bug
and keeps its traceback.
"""


class UserInputError(ValueError):
    """Bad input from the user: the message names the field and what is allowed."""
