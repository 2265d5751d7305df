"""The demo's ROS domain: --domain-id, else the user's ROS_DOMAIN_ID, else its own pick in 1..101; `make demo`
does not force one."""

from __future__ import annotations

import random
import re
from pathlib import Path

import pytest

from pedirl_ros.demo import OWN_DOMAINS, DemoError, choose_domain, main

ROOT = Path(__file__).resolve().parents[1]


def test_domain_id_option_then_environment_then_own_pick() -> None:
    rng = random.Random(5)
    assert choose_domain(7, {"ROS_DOMAIN_ID": "17"}, rng) == (7, "--domain-id")
    assert choose_domain(None, {"ROS_DOMAIN_ID": "17"}, rng) == (17, "ROS_DOMAIN_ID")
    assert choose_domain(None, {"ROS_DOMAIN_ID": "0"}, rng) == (0, "ROS_DOMAIN_ID")
    picks = {choose_domain(None, {}, rng)[0] for _ in range(2000)}
    assert min(picks) >= 1 and max(picks) <= 101 and OWN_DOMAINS == (1, 101)
    assert len(picks) > 90  # spread over the range, not a fixed id
    assert choose_domain(None, {"ROS_DOMAIN_ID": "  "}, rng)[1].startswith("chosen at random")


@pytest.mark.parametrize("bad", ["abc", "-1", "233", "1e3"])
def test_bad_ros_domain_id_is_one_line_and_exit_2(bad: str, monkeypatch, capsys, tmp_path: Path) -> None:
    with pytest.raises(DemoError, match=r"ROS_DOMAIN_ID: expected a number in 0\.\.232"):
        choose_domain(None, {"ROS_DOMAIN_ID": bad}, random.Random(0))
    monkeypatch.setenv("ROS_DOMAIN_ID", bad)
    assert main(["--output", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ROS_DOMAIN_ID" in err[0]
    assert not (tmp_path / "run").exists()  # refused before anything was started or created


def test_makefile_does_not_force_a_domain() -> None:
    text = (ROOT / "Makefile").read_text()
    assert re.search(r"^\s*(export\s+)?ROS_DOMAIN_ID\s*[:?+]?=", text, flags=re.M) is None
    assert re.search(r"^demo:.*\n\t\$\(BIN\)/pedirl-demo \$\(DEMO_ARGS\)$", text, flags=re.M)
