"""The ``pomdppy`` peer's controller: pomcp's macro model searched by ``pomdp_py.POMCP``.

Imported only once pomdp-py is known to be installed (``pomdppy_planner.import_pomdp_py``).
pomdp-py sees the model through a black box (``MacroBlackbox``): a state is a particle of the
decision's set plus what the macros so far did to it (robot cell, seen mask, job states, the
particle's objects found), one step is one call of the jitted ``macro_transition``, and the
observation of a macro is the list of objects it revealed (cell, primitive, receptacle), which is
all the robot would learn (sight is deterministic given the path).
"""

from __future__ import annotations

import numpy as np
import pomdp_py

from tidyplan.planners.pomcp.controller import ParticleSet, PomcpController, followable
from tidyplan.planners.pomcp.model import BeliefMacros, macro_candidates, macro_transition, root_estimate

#: Simulations per ``POMCP.plan`` call between budget checks: under an iterations budget ...
CHUNK = 32
#: ... and under a seconds budget (a simulation is a whole rollout in Python: milliseconds).
TIMED_CHUNK = 2
#: The label of the one action of a state where nothing is left to do.
STOP = -1


class Macro(pomdp_py.Action):
    """A macro by its label (pomcp's: ``k < n`` do job k, ``n + b`` look at region b; ``STOP``)."""

    def __init__(self, label: int):
        self.label = int(label)
        self.name = str(label)

    def __hash__(self):
        return self.label

    def __eq__(self, other):
        return isinstance(other, Macro) and other.label == self.label


class Revealed(pomdp_py.Observation):
    """What a macro revealed: ``(cell, toss, receptacle)`` per object, in the order found."""

    def __init__(self, key: tuple):
        self.key = key
        self._hash = hash(key)

    def __hash__(self):
        return self._hash

    def __eq__(self, other):
        return isinstance(other, Revealed) and other.key == self.key


NOTHING = Revealed(())


class MacroState(pomdp_py.State):
    """A search state (see the module docstring); immutable, so copies are the object itself.
    ``base`` is the base policy's macro there (-1: the end, nothing left); ``cands`` its candidate
    macros, listed when pomdp-py first asks (``MacroBlackbox.candidates``)."""

    def __init__(self, k, cell, seen, st, found, n_found, base):
        self.k, self.cell, self.seen, self.st, self.found, self.n_found = k, cell, seen, st, found, n_found
        self.base = base
        self.cands = None

    def __deepcopy__(self, memo):
        return self

    def __hash__(self):
        return hash((self.k, self.cell, self.n_found, self.seen.tobytes(), self.st.tobytes()))

    def __eq__(self, other):
        return (isinstance(other, MacroState) and (self.k, self.cell, self.n_found) == (other.k, other.cell, other.n_found)
                and np.array_equal(self.seen, other.seen) and np.array_equal(self.st, other.st))


class InTurn(pomdp_py.Particles):
    """The decision's particles, handed out in turn (the k-th draw is particle k mod P)."""

    def __init__(self, particles):
        super().__init__(particles)
        self.turn = 0

    def random(self):
        s = self.particles[self.turn % len(self.particles)]
        self.turn += 1
        return s


class MacroBlackbox(pomdp_py.BlackboxModel):
    """(next state, observation, reward = -seconds, steps) of a macro on a particle."""

    def __init__(self, M: BeliefMacros, horizon: int):
        self.M, self.horizon = M, int(horizon)
        self.actions = {}
        self.calls = 0

    def action(self, label: int) -> Macro:
        a = self.actions.get(label)
        if a is None:
            a = self.actions[label] = Macro(label)
        return a

    def state(self, k: int, s: MacroState = None, a: int = -1) -> tuple[MacroState, float]:
        """The state after macro ``a`` from ``s`` (``s`` None: particle ``k``'s root state) and its seconds."""
        M = self.M
        if s is None:
            seen, st, found, n_found, cell = M.root_seen, M.st0, np.zeros(max(M.u, 1), np.int64), 0, M.root_cell
        else:
            seen, st, found, n_found, cell = s.seen, s.st, s.found, s.n_found, s.cell
        out_seen, out_st, out_found = np.empty_like(seen), np.empty_like(st), np.empty_like(found)
        self.calls += 1
        cost, cell, n_found, base = macro_transition(M, k, cell, seen, st, found, n_found, a, out_seen, out_st, out_found)
        return MacroState(k, int(cell), out_seen, out_st, out_found, int(n_found), int(base)), float(cost)

    def candidates(self, s: MacroState) -> list:
        """The candidate macro labels of ``s`` (none at the end)."""
        if s.cands is None:
            if s.base < 0:
                s.cands = []
            else:
                cands = np.empty(len(self.M.acts), np.int64)
                m = macro_candidates(self.M, s.k, s.cell, s.seen, s.st, s.found, s.n_found, cands)
                s.cands = cands[:m].tolist()
        return s.cands

    def sample(self, state, action):
        if state.base < 0:  # the end: nothing left, and no further steps (ends a rollout at once)
            return state, NOTHING, 0.0, self.horizon
        nxt, cost = self.state(state.k, state, action.label)
        if nxt.n_found == state.n_found:
            return nxt, NOTHING, -cost, 1
        M, k = self.M, state.k
        key = tuple((int(M.pcell[k, i]), bool(M.ptoss[k, i]), int(M.prec[k, i])) for i in nxt.found[state.n_found:nxt.n_found])
        return nxt, Revealed(key), -cost, 1


class MacroPolicy(pomdp_py.RolloutPolicy):
    """A state's candidate macros (``STOP`` alone at the end), and the base policy for rollouts."""

    def __init__(self, box: MacroBlackbox):
        self.box = box

    def get_all_actions(self, state=None, history=None):
        cands = self.box.candidates(state) if state is not None else []
        return [self.box.action(a) for a in cands] if cands else [self.box.action(STOP)]

    def rollout(self, state, history=None):
        return self.box.action(state.base if state.base >= 0 else STOP)


class PomdpPyController(PomcpController):
    """One episode of ``pomdppy``: ``PomcpController`` with each search done by pomdp-py's POMCP."""

    def __init__(self, map_world, observe, budget, params, pomdp_py_module):
        super().__init__(map_world, observe, budget, params)
        self.pomdp_py = pomdp_py_module
        self.base.name = "pomdppy"
        self.model_calls = 0  # black-box steps, all decisions

    def _search(self, view, wanted, meter) -> bool:
        """One decision by pomdp-py's POMCP; False when it found no macro to follow now."""
        p = self.p
        M, rep, ent, dist, parent = self._decision(view, wanted)
        bud = meter.budget
        n = min(p.particles, bud.iterations) if bud.iterations is not None else p.particles
        ps = ParticleSet(self._set_pool, M.u, float(M.p_toss), M.n_rec, self.rng, n)
        ps.grow(n)
        M = ps.into(M)
        scale = float(root_estimate(M, 8))
        scale = scale if scale > 0 else 1.0
        box = MacroBlackbox(M, p.max_depth)
        policy = MacroPolicy(box)
        roots = [box.state(k)[0] for k in range(n)]
        agent = self.pomdp_py.Agent(InTurn(roots), policy, blackbox_model=box)
        chunk = TIMED_CHUNK if bud.seconds is not None else CHUNK
        self.searches += 1
        first = True
        while first or not meter.exhausted():
            n_it = chunk
            if bud.iterations is not None:
                n_it = max(1, min(n_it, bud.iterations - meter.iterations))
            planner = self.pomdp_py.POMCP(max_depth=p.max_depth, discount_factor=1.0, num_sims=n_it,
                                          exploration_const=p.c_uct * scale, rollout_policy=policy)
            planner.plan(agent)
            meter.tick(n_it)
            self.iterations += n_it
            first = False
        self.model_calls += box.calls
        # the root action of highest value this view can follow (ties: more visits, then the smaller label)
        best, key = -1, None
        for action, q in agent.tree.children.items():
            if q.num_visits <= 0 or action.label < 0 or not followable(view, M, rep, action.label):
                continue
            k = (-float(q.value), -int(q.num_visits), action.label)
            if key is None or k < key:
                best, key = action.label, k
        self.tree = None
        return self._follow(view, M, rep, best, ent, dist, parent)


__all__ = ["PomdpPyController", "MacroBlackbox", "MacroPolicy", "MacroState", "Macro", "Revealed", "InTurn"]
