"""`pedirl fit`'s library call (analysis/fit.py): what the data is called in the figure, and an empty file."""

from __future__ import annotations

import pytest

from pedirl_ros.analysis.fit import data_label
from pedirl_ros.cli.main import main
from pedirl_ros.core.demonstrations import demonstration_from_states


def test_the_data_is_named_by_its_source(exp2) -> None:
    path = [exp2.start, exp2.state((1, 2))]

    def demos(*sources: str):
        return [demonstration_from_states(exp2, path, demo=str(k), hypothesis="ooo", condition="show",
                                          participant="p", meta={"source": s}) for k, s in enumerate(sources)]

    assert data_label(demos("comdem-data-code@abc", "comdem-data-code@def")).startswith("Human data")
    assert data_label(demos("pedirl sample")).startswith("Synthetic data")
    assert data_label(demos("pedirl sample", "comdem-data-code@abc")).startswith("Data as given")
    assert data_label([]).startswith("Data as given")


def test_a_file_without_demonstrations_is_one_line(tmp_path, capsys: pytest.CaptureFixture) -> None:
    empty = tmp_path / "none.jsonl"
    empty.write_text("")
    assert main(["fit", str(empty), "--jobs", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "demonstration" in err, err
