"""lipbench from Python: the same evaluation as the `lipbench` executable, in-process.

    import lipbench
    result = lipbench.eval("data/vocaset", "out/faceformer", split="test")   # = `lipbench eval --json`
    result["metrics"]["lip_max"]["value"]                                    # mm

    scores = lipbench.score(gt, pred, regions={"lips": lips_idx})            # one sequence, {metric: value}

    s = lipbench.Scorer(regions={"lips": lips_idx})
    for seq_id, gt, pred in batches:
        s.add(gt, pred, sequence_id=seq_id)
    s.result()                                                               # the eval dict

Arrays are (T, V*3) or (T, V, 3), metres, float32 (borrowed without a copy when contiguous) or
float64, numpy or anything numpy.asarray accepts (a CPU torch tensor). docs/PYTHON.md has the
details. Errors are lipbench.Error subclasses that are also the built-in exception a Python
caller expects: InputError / FormatError / UnsupportedFormat are ValueError, a missing file is
FileNotFound (a FileNotFoundError), IOError is OSError. The message is the one line the CLI
prints, with its flags written as the call's keyword arguments (`pred_units="mm"`, not
`--pred-units mm`).

    try:
        lipbench.eval(data, pred)
    except lipbench.Error as e:      # any of them; e.file and e.reason are the message's parts
        print(e)
"""
import builtins as _builtins


class Error(Exception):
    """Base of lipbench's errors. `file` is the file (or argument) the error is about, `reason` the rest."""

    file = ""
    reason = ""


class InputError(Error, ValueError):
    """Bad arguments or unusable input (wrong shape or dtype, millimetres, unknown metric, inconsistent files)."""


class FormatError(InputError):
    """Malformed data inside a file or array (truncated, lying header, NaN/Inf in vertices)."""


class UnsupportedFormat(InputError):
    """A file of a kind lipbench does not read: an unknown extension, a plain file where a folder
    or a lipbench .h5 store is expected."""


class IOError(Error, _builtins.OSError):  # noqa: A001 - lipbench.IOError mirrors lipbench::IOError
    """Operating-system failures while reading or writing."""


class FileNotFound(Error, _builtins.FileNotFoundError):
    """An input file or folder that does not exist (`errno` is ENOENT). Not an InputError / ValueError."""


class Group(dict):
    """An HDF5 group as `lipbench.read` returns it: a dict member name → value (a Group, a numpy
    array, a numpy scalar, a str or a nested list of str, None for an empty dataset), with the
    group's own attributes in `attrs` and its datasets' attributes in `dataset_attrs`
    (dataset name → {attribute: value}, for the datasets that have any)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.attrs = {}
        self.dataset_attrs = {}


from ._lipbench import __version__, _set_error_classes, eval, score, Scorer  # noqa: E402

_set_error_classes(Error, InputError, FormatError, IOError, FileNotFound, UnsupportedFormat)

try:  # added in later steps of the module; absent in builds that predate them
    from ._lipbench import Imitator  # noqa: F401
except ImportError:
    pass
try:
    from ._lipbench import Model  # noqa: F401
except ImportError:
    pass
try:
    from ._lipbench import read  # noqa: F401
except ImportError:
    pass
try:
    from ._lipbench import merge  # noqa: F401
except ImportError:
    pass

__all__ = ["Error", "InputError", "FormatError", "UnsupportedFormat", "IOError", "FileNotFound", "Group", "eval", "score", "Scorer",
           "Imitator", "read", "merge", "__version__"]
