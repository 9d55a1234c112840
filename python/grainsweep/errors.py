"""The errors of the grainsweep package: every failure is a GrainsweepError."""


class GrainsweepError(Exception):
    """A failure, with the server's or the command line's message.

    `message` is the text of the server's {"error": ...} body or of the command's standard
    error; `status` the HTTP status (None without one); `exit_code` the exit status of the
    grainsweep command (None without one).
    """

    def __init__(self, message, status=None, exit_code=None):
        super().__init__(message)
        self.message = message
        self.status = status
        self.exit_code = exit_code

    def __str__(self):
        if self.status is not None:
            return f"{self.message} (HTTP {self.status})"
        return self.message


class UnknownColumn(GrainsweepError, LookupError):
    """find() was given a column the campaign's table does not have."""
