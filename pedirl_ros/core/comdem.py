"""The paper's public Experiment 2 demonstrations (repository markkho/comdem-data-code), read in place.

That repository calls the colored-tile experiment "exp1": its file ``experiments/data/exp1-demon_trajs.pd.pkl``
is a pandas DataFrame with one row per demonstration and the columns ``cond`` (``do`` / ``show``),
``participant``, ``rf`` (the reward code over (orange, purple, cyan), as our exp2 hypotheses) and ``traj``,
a list of ``((x, y), action)`` steps with (0, 0) the lower-left cell and actions ``^ v < >``, whose last
action enters the goal. Those are our exp2 world's cells and actions, so the conversion is a renaming.

The data has no licence: nothing of it is shipped; the user passes the path of their copy.

A pickle can run code when it is loaded. This reader does not use `pickle.load` or `pandas.read_pickle`:
its unpickler refuses every global other than the few that a DataFrame of lists and tuples needs
(`ALLOWED_GLOBALS`), so a hostile file is refused with one line instead of running anything.
pandas (the ``data`` extra: ``pip install 'pedirl_ros[data]'``) is imported only here, when a file is read.
"""

from __future__ import annotations

import io
import os
import pickle
from pathlib import Path

from pedirl_ros.core.demonstrations import Demonstration, build_demonstration
from pedirl_ros.core.errors import DemonstrationError, PedirlError
from pedirl_ros.core.world import World

COLUMNS = ("cond", "participant", "rf", "traj")
"""Columns the demonstrations DataFrame must have."""

ALLOWED_GLOBALS = frozenset({
    ("builtins", "slice"),
    ("__builtin__", "slice"),
    ("_codecs", "encode"),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.numeric", "_frombuffer"),
    ("numpy._core.numeric", "_frombuffer"),
    ("pandas.core.frame", "DataFrame"),
    ("pandas", "DataFrame"),
    ("pandas", "Index"),
    ("pandas", "RangeIndex"),
    ("pandas", "StringDtype"),
    ("pandas.arrays", "StringArray"),
    ("pandas._libs.arrays", "__pyx_unpickle_NDArrayBacked"),
    ("pandas.core.indexes.base", "_new_Index"),
    ("pandas.core.indexes.base", "Index"),
    ("pandas.core.indexes.range", "RangeIndex"),
    ("pandas.core.internals.managers", "BlockManager"),
    ("pandas.core.internals", "BlockManager"),
    ("pandas.core.internals.blocks", "new_block"),
    ("pandas.core.internals.blocks", "Block"),
    ("pandas.core.internals.blocks", "ObjectBlock"),
    ("pandas._libs.internals", "_unpickle_block"),
})
"""(module, name) pairs the unpickler may resolve: the classes of a pandas DataFrame of Python objects, numbers and
strings, as pandas 1.x (the published file) and pandas 3 (a file saved again) write them."""

MAX_FILE_BYTES = 64 * 1024 * 1024
"""Largest file read (the published one is 54 kB)."""

CONDITIONS = {"do": "do", "show": "show"}


RENAMED_GLOBALS = {
    ("pandas.core.indexes.numeric", "Int64Index"): ("pandas.core.indexes.base", "Index"),
    ("pandas.core.indexes.numeric", "UInt64Index"): ("pandas.core.indexes.base", "Index"),
    ("pandas.core.indexes.numeric", "Float64Index"): ("pandas.core.indexes.base", "Index"),
}
"""pandas 1.x index classes (the published learner file has an Int64Index) and what pandas 2+ calls them."""


class _RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> object:
        module, name = RENAMED_GLOBALS.get((module, name), (module, name))
        if (module, name) not in ALLOWED_GLOBALS:
            raise pickle.UnpicklingError(f"refusing to load {module}.{name}")
        if module.startswith("numpy.core."):  # numpy 2 moved numpy.core to numpy._core
            module = "numpy._core." + module[len("numpy.core."):]
        if module == "__builtin__":  # protocol 2 spells builtins the Python 2 way
            module = "builtins"
        return super().find_class(module, name)


def load_frame(
    path: Path, error: type[PedirlError] = DemonstrationError, kind: str = "comdem demonstrations"
) -> object:
    """The object in a pickle of the comdem data, loaded with the restricted unpickler; `error` naming the
    file when it cannot be read or names a global outside ALLOWED_GLOBALS. kind: what the file should be."""
    try:
        import pandas  # noqa: F401  (the DataFrame classes the pickle names)
    except ImportError:
        raise error(
            f"{path}: reading the comdem data needs pandas: pip install 'pedirl_ros[data]'"
        ) from None
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from None
    if not path.is_file():
        raise error(f"{path}: not a file")
    if size > MAX_FILE_BYTES:
        raise error(f"{path}: {size} bytes; expected a {kind} pickle of at most "
                    f"{MAX_FILE_BYTES // (1024 * 1024)} MiB")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from None
    try:
        return _RestrictedUnpickler(io.BytesIO(data)).load()
    except pickle.UnpicklingError as exc:
        raise error(f"{path}: not a {kind} pickle: {exc}") from None
    except Exception as exc:  # a truncated or foreign pickle fails in many ways; report it on one line
        raise error(f"{path}: not a {kind} pickle ({type(exc).__name__}: "
                    f"{str(exc)[:200]})") from None


def _steps(raw: object, where: str) -> list[tuple[int, int, str | None]]:
    if not isinstance(raw, (list, tuple)) or not raw:
        raise DemonstrationError(f"{where}: field 'traj': expected a non-empty list of ((x, y), action), "
                                 f"got {type(raw).__name__}")
    steps: list[tuple[int, int, str | None]] = []
    for i, step in enumerate(raw):
        ok = (isinstance(step, (list, tuple)) and len(step) == 2 and isinstance(step[0], (list, tuple))
              and len(step[0]) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in step[0])
              and isinstance(step[1], str))
        if not ok:
            raise DemonstrationError(f"{where}: field 'traj[{i}]': expected ((x, y), action), got {step!r:.80}")
        steps.append((int(step[0][0]), int(step[0][1]), step[1]))
    return steps


def read_comdem(path: str | os.PathLike, world: World, *, world_ref: str = "exp2") -> list[Demonstration]:
    """Read ``exp1-demon_trajs.pd.pkl`` of comdem-data-code as demonstrations of `world` (our exp2).

    One Demonstration per row, id ``<participant>-<rf>`` (a suffix ``-2``, ``-3`` if a participant repeats a
    code), condition ``do`` / ``show``. Every step is checked against the world as any demonstrations file
    is; a problem raises DemonstrationError naming the file, the row and the field.
    """
    p = Path(path)
    frame = load_frame(p)
    columns = getattr(frame, "columns", None)
    if columns is None or not hasattr(frame, "itertuples"):
        raise DemonstrationError(f"{p}: expected a pandas DataFrame, got {type(frame).__name__}")
    missing = [c for c in COLUMNS if c not in list(columns)]
    if missing:
        raise DemonstrationError(f"{p}: expected the columns {', '.join(COLUMNS)}; missing {', '.join(missing)}")
    demos: list[Demonstration] = []
    seen: dict[str, int] = {}
    for row, (cond, participant, rf, traj) in enumerate(frame[list(COLUMNS)].itertuples(index=False, name=None)):
        where = f"{p}: row {row}"
        if cond not in CONDITIONS:
            raise DemonstrationError(f"{where}: field 'cond': expected do or show, got {cond!r}")
        if not isinstance(participant, str) or not participant:
            raise DemonstrationError(f"{where}: field 'participant': expected a name, got {participant!r}")
        if not isinstance(rf, str):
            raise DemonstrationError(f"{where}: field 'rf': expected a reward code, got {rf!r}")
        base = f"{participant}-{rf}"
        seen[base] = seen.get(base, 0) + 1
        demo_id = base if seen[base] == 1 else f"{base}-{seen[base]}"
        demos.append(build_demonstration(
            world, demo=demo_id, hypothesis=rf, condition=CONDITIONS[cond], participant=participant,
            steps=_steps(traj, where), where=where,
            field_of_step=[f"traj[{i}]" for i in range(len(traj))], world_ref=world_ref,
            meta={"source": "comdem-data-code exp1-demon_trajs", "row": row},
        ))
    if not demos:
        raise DemonstrationError(f"{p}: no demonstrations in the file")
    return demos
