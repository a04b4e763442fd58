"""The bound library: static port distances and the relaxations every method's bounds come from.

* ``ports``: the one definition of an item's ports (cells a job can start or end on).
* ``static``: static port distances (``StaticModel``: start/receptacle/object port to port, on the
  floor without objects), the model ordering, mcts and the ortools/lkh peers search on.
* ``relaxations``: certified lower bounds on the travel left: assignment, arborescence and
  incoming arcs over the static job matrix (``lower_bound_cells``, ``job_matrix``), and Held-Karp
  over jobs (``relaxed_table``, the exact no-blocking optimum for few jobs).
* ``lagrangian``: the port Lagrangian (``PortLagrangian``): the assignment bound with potentials on
  every port node and multipliers on subtour cuts (the assignment's cycles), raised by subgradient
  ascent, anytime; the port-level bound at a thousand jobs.
* ``octile_bound``: the bound without a static port model (``OctileBound``): box-octile legs and
  an anytime assignment whose dual bound holds after any chunk of rows; cheap enough for every floor.
* ``hungarian``: the assignment solver (``ChunkedAssignment``), resumable a chunk of rows at a time,
  whose dual value is a bound at any point; the Lagrangian's and the octile bound's.
* ``cost_to_go``: rtdp's admissible heuristics (``zero``, ``max_leg``, ``relaxed``) as numba
  tables over static distance fields from the ports, evaluated per state by ``h_eval``.

Every distance here is on the static floor (objects only add blocking and remove ports), so every
value is a lower bound of the same quantity on the real floor.
"""

from tidyplan.search.bounds.relaxations import ARBORESCENCE_MAX_JOBS, job_matrix, lower_bound_cells
from tidyplan.search.bounds.lagrangian import LagrangianResult, PortLagrangian, lagrangian_bound
from tidyplan.search.bounds.static import StaticModel, build_static, octile_model
from tidyplan.search.bounds.octile_bound import OctileBound, octile_bound

__all__ = ["lower_bound_cells", "job_matrix", "ARBORESCENCE_MAX_JOBS", "PortLagrangian", "LagrangianResult",
           "lagrangian_bound", "StaticModel", "build_static", "octile_model", "OctileBound", "octile_bound"]
