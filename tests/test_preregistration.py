"""A test-split run needs a committed pre-registration that matches it exactly."""

from __future__ import annotations

import subprocess

import pytest

from uanb.studies.preregistration import PreregistrationError, make_plan, require_preregistered, write_preregistration


def _plan(seeds=(13000, 13001, 13002), tau=0.00625, t_pick=1.02, inference="bf16"):
    from uanb.evaluate import greedy, ua

    methods = [greedy().to_dict(), ua(tau, calibrated=True, heads=("pick",), name="ua_pick_cal").to_dict()]
    return make_plan("ab" * 32, "ravens-sim-1", {"kits": {"pick": t_pick, "place": 0.9}}, methods,
                     {"kits": list(seeds)}, inference=inference)


@pytest.fixture
def repo(tmp_path):
    for args in (["init", "-q"], ["config", "user.email", "t@example.org"], ["config", "user.name", "t"],
                 ["config", "commit.gpgsign", "false"]):
        subprocess.run(["git", *args], cwd=tmp_path, check=True)
    return tmp_path


def _commit(repo, path):
    subprocess.run(["git", "add", path.name], cwd=repo, check=True)
    subprocess.run(["git", "commit", "-q", "-m", "plan"], cwd=repo, check=True)


def test_a_committed_matching_plan_is_accepted_also_for_a_prefix_of_its_seeds(repo):
    path = write_preregistration(repo / "prereg.json", _plan(), {"statistic": "paired difference, SE"})
    _commit(repo, path)
    require_preregistered(path, _plan())
    require_preregistered(path, _plan(seeds=(13000, 13001)))


@pytest.mark.parametrize("changed", [dict(tau=0.01), dict(t_pick=1.1), dict(seeds=(13000, 13005))])
def test_a_run_that_differs_from_the_registered_plan_is_refused(repo, changed):
    path = write_preregistration(repo / "prereg.json", _plan(), {})
    _commit(repo, path)
    with pytest.raises(PreregistrationError, match="differs"):
        require_preregistered(path, _plan(**changed))


def test_a_missing_or_uncommitted_pre_registration_is_refused(repo):
    with pytest.raises(PreregistrationError, match="no pre-registration"):
        require_preregistered(repo / "prereg.json", _plan())
    path = write_preregistration(repo / "prereg.json", _plan(), {})
    with pytest.raises(PreregistrationError, match="not tracked"):
        require_preregistered(path, _plan())
    _commit(repo, path)
    path.write_text(path.read_text().replace("13002", "13003"))
    with pytest.raises(PreregistrationError, match="not committed"):
        require_preregistered(path, _plan())


def test_an_existing_pre_registration_is_never_overwritten_with_another_plan(repo):
    path = write_preregistration(repo / "prereg.json", _plan(), {})
    with pytest.raises(PreregistrationError, match="another plan"):
        write_preregistration(path, _plan(tau=0.01), {})


def test_an_existing_pre_registration_is_never_overwritten_with_another_analysis(repo):
    path = write_preregistration(repo / "prereg.json", _plan(), {"prefixes": [250, 500]})
    before = path.read_bytes()
    assert write_preregistration(path, _plan(), {"prefixes": [250, 500]}) == path  # the same: left as it is
    with pytest.raises(PreregistrationError, match="another analysis"):
        write_preregistration(path, _plan(), {"prefixes": [500]})
    assert path.read_bytes() == before


def test_a_multi_part_pre_registration_gates_each_run_against_its_own_part(repo):
    from uanb.studies.preregistration import registered_config_ids, registered_part, write_preregistrations

    plans = {"peract-L1": _plan(tau=0.03), "peract-L3": _plan(tau=0.05, t_pick=2.5)}
    path = write_preregistrations(repo / "prereg.json", plans, {"statistic": "slope over levels"})
    _commit(repo, path)
    one = require_preregistered(path, _plan(tau=0.03), part="peract-L1")
    three = require_preregistered(path, _plan(tau=0.05, t_pick=2.5, seeds=(13000,)), part="peract-L3")
    assert one.path.endswith("#peract-L1") and one.config_ids != three.config_ids
    with pytest.raises(PreregistrationError, match="differs"):  # L1's plan is not L3's
        require_preregistered(path, _plan(tau=0.03), part="peract-L3")
    with pytest.raises(PreregistrationError, match="no part 'cliport-L1'; its parts: peract-L1, peract-L3"):
        require_preregistered(path, _plan(), part="cliport-L1")
    with pytest.raises(PreregistrationError, match="name the part"):
        require_preregistered(path, _plan(tau=0.03))
    import json

    view = registered_part(json.loads(path.read_text()), "peract-L3", path)
    assert set(registered_config_ids(path, view).values()) == set(three.config_ids)
    with pytest.raises(PreregistrationError, match="not changed in place"):
        write_preregistrations(path, {"peract-L1": _plan(tau=0.04)}, {"statistic": "slope over levels"})
    assert write_preregistrations(path, plans, {"statistic": "slope over levels"}) == path  # the same: left as it is
