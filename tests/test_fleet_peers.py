"""The fleet peers (issue 21 item 5): ``ortools`` and ``pyvrp`` on the fleet routing model, their
routes executed by the fleet path layer and judged; the one budget contract with an injected
clock; a clear install hint when the extra is missing; ``tidyplan run`` runs them on a fleet file."""

import builtins

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.budget import grace_seconds
from tidyplan.fleet.judge import judge
from tidyplan.planners.peers.fleet_routes import route_trips, routing_model

from test_fleet_baseline import _random_fleet
from test_ordering_budget import FakeClock
from test_fleet_run import FLEET_SMALL, run_json

PEERS = ["ortools", "pyvrp"]
MODULE = {"ortools": "ortools", "pyvrp": "pyvrp"}


def test_route_trips_cut_where_the_basket_is_empty_or_full():
    route = [("pickup", 0), ("toss", 1), ("delivery", 0), ("pickup", 2), ("pickup", 3), ("delivery", 3),
             ("pickup", 4), ("delivery", 2), ("delivery", 4), ("toss", 5)]
    assert route_trips(route, 3) == [[0, 1], [2, 3, 4], [5]]
    assert route_trips(route, 2) == [[0, 1], [2, 3], [4], [5]]
    assert route_trips(route, 1) == [[0], [1], [2], [3], [4], [5]]


def test_the_routing_model_is_the_static_tables():
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    m = routing_model(fw)
    k, n = fw.n_robots, fw.n_objects
    assert m.dist.shape == (k + n + 4, k + n + 4) and np.all(m.dist[:, :k] == 0)
    assert np.all(np.isfinite(m.dist)) and m.toss.sum() == 4


@pytest.mark.parametrize("name", PEERS)
@pytest.mark.parametrize("collisions", ["ignore", "avoid"])
def test_peer_plans_on_random_fleets_are_judged_valid(name, collisions):
    pytest.importorskip(MODULE[name])
    rng = np.random.default_rng(5)
    n_ok = 0
    for _ in range(12):
        try:
            fw = _random_fleet(rng, collisions)
        except tp.ScenarioError:
            continue
        try:
            plan, stats = tp.make_planner(name).plan_fleet(fw, tp.Budget(iterations=50))
        except tp.PlannerRefusedError:
            continue  # a deadlock of the path layer (repair is fleetpath's item)
        res = judge(fw, plan)  # raises on an invalid plan
        assert sum(r.objects for r in res.robots) == fw.n_objects and stats["t_total"] == res.t_total
        n_ok += 1
    assert n_ok >= 6


@pytest.mark.parametrize("name", PEERS)
def test_peers_keep_the_budget_contract_with_an_injected_clock(name):
    """Every clock reading costs 1 ms: the meter's used seconds stay within s + grace, setup and
    path layer included."""
    pytest.importorskip(MODULE[name])
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    for secs in (0.05, 0.3):
        plan, stats = tp.make_planner(name).plan_fleet(fw, tp.Budget(seconds=secs, clock=FakeClock(1e-3)))
        assert stats["budget"]["used_s"] <= secs + grace_seconds(secs)
        judge(fw, plan)


@pytest.mark.parametrize("name,module,hint", [("ortools", "ortools", r"pip install ortools \(or tidyplan\[ortools\]\)"),
                                              ("pyvrp", "pyvrp", r"pip install pyvrp \(or tidyplan\[pyvrp\]\)")])
def test_without_the_extra_the_error_says_how_to_install_it(monkeypatch, name, module, hint):
    real = builtins.__import__

    def missing(mod, *a, **k):
        if mod == module or mod.startswith(module + "."):
            raise ImportError(f"no {module}")
        return real(mod, *a, **k)

    monkeypatch.setattr(builtins, "__import__", missing)
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    with pytest.raises(tp.TidyplanError, match=hint):
        tp.make_planner(name).plan_fleet(fw, tp.Budget(seconds=1))


def test_pyvrp_refuses_a_single_robot_instance():
    pytest.importorskip("pyvrp")
    sc = tp.Scenario(width=4, height=3, start=(0, 0), receptacles=(("bin", (3, 2)),),
                     objects=(tp.ObjectSpec((2, 0), "toss", "bin"),))
    with pytest.raises(tp.PlannerRefusedError, match="fleets only"):
        tp.make_planner("pyvrp").plan(tp.CleanupMDP(tp.World.from_scenario(sc)))


def test_run_runs_the_peers_on_a_fleet_file(capsys):
    pytest.importorskip("ortools")
    pytest.importorskip("pyvrp")
    recs = run_json(capsys, FLEET_SMALL, "--planner", "ortools", "--planner", "pyvrp", "--episodes", "1",
                    "--budget", "0.5s")
    peers = [r for r in recs if r["planner"] in PEERS]
    assert len(peers) == 2 and all(r["valid"] and not r.get("refused") for r in peers)
    for r in peers:
        assert r["t_total"] == r["makespan"] >= r["lower_bound"] > 0 and r["stats"]["budget"]["requested_s"] == 0.5


def test_the_fallback_routes_do_every_job_once_in_trips_of_the_basket():
    fw = tp.FleetWorld.from_scenario(tp.load_instances(FLEET_SMALL)[0])
    from tidyplan.planners.peers.fleet_routes import execute_routes, fallback_routes

    routes = fallback_routes(routing_model(fw))
    picked = sorted(i for r in routes for kind, i in r if kind != "delivery")
    assert picked == list(range(fw.n_objects)) and len(routes) == fw.n_robots
    plan, res = execute_routes(fw, routes, "fallback")
    assert sum(r.objects for r in res.robots) == fw.n_objects
