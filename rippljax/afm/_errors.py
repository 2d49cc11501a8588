"""The one error type of the AFM readers: a file that cannot be measured, named in the message."""


class AfmFileError(ValueError):
    """A topography file that cannot be read or measured.

    The message starts with the file name and says what is wrong, in one line;
    ``rippljax measure`` prints it and exits with code 2.
    """

    def __init__(self, path, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class MissingPixelSize(AfmFileError):
    """A file of heights alone (an array, a headerless text): its pixel size must be given by the caller."""
