"""``python -m choreo.cli COMMAND ...``: the ``choreo`` command, e.g. for ``torchrun -m choreo.cli train ...``."""

from . import app

app(prog_name="choreo")
