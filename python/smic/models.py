"""Model registry and the model API (mass matrix, nonlinear effects, kinematics, ...).

The list of models, their coordinates, parameter names, units, defaults and channel names all
come from the manifests compiled into ``smic._core`` by the build; nothing here repeats them.
"""

from __future__ import annotations

import difflib
import functools
import json
from types import MappingProxyType
from typing import Mapping

import numpy as np

from . import _core
from .exceptions import ConfigError


def list_models() -> list[str]:
    """Names of the registered models: the built-ins, then the user models loaded into this
    process by :func:`smic.compile_model`."""
    return list(_core.list_models())


def _suggest(name, options) -> str:
    close = difflib.get_close_matches(str(name), list(options), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def get_model(name: str) -> "Model":
    """Return the registered model ``name`` (a built-in or a compiled user model).

    Raises
    ------
    ConfigError
        If no model has that name (the message lists the registered ones).
    """
    if not isinstance(name, str):
        raise ConfigError(f"model = {name!r}: expected a model name; registered models: "
                          f"{', '.join(_core.list_models())}")
    m = _LOADED.get(name)  # a user model: the newest compile of that name
    return m if m is not None else _get_model(name)


#: user models loaded into this process, by name (the newest load of a name wins);
#: :func:`register_loaded` fills it, :func:`get_model` reads it first
_LOADED: dict[str, "Model"] = {}


def register_loaded(model: "Model") -> "Model":
    """Make a model loaded at run time (``smic.compile_model``) what ``get_model(name)``
    returns from now on in this process; models handed out before keep working."""
    _LOADED[model.name] = model
    return model


@functools.lru_cache(maxsize=None)
def _get_model(name: str) -> "Model":
    if name not in _core.list_models():
        raise ConfigError(f"model: unknown model {name!r}{_suggest(name, _core.list_models())}; "
                          f"registered models: {', '.join(_core.list_models())}")
    return Model(_core.get_model(name))


def _real(name, value) -> np.ndarray:
    """``value`` as a float array; ConfigError for strings, bools, complex numbers, objects."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected an array of real numbers, got {value!r}") from None
    if a.dtype.kind not in "iuf":
        raise ConfigError(f"{name}: expected real numbers, got dtype {a.dtype} ({value!r})")
    return a.astype(float)


class Model:
    """A compiled model: names, units, defaults and its generated functions.

    Attributes
    ----------
    name : str
    coordinates : tuple of str
        Names of X, flexible (fast) coordinates first.
    flexible, rigid : tuple of str
        Fast and slow coordinate names.
    task_rows, task_units : tuple of str
        Names and units of the task rows (m).
    task_angles : tuple of bool
        Which task rows are angles (their error is wrapped to (-pi, pi]).
    actuated : tuple of str
        The actuated coordinates: the slow velocities, each driven by input channel ``u.<name>``.
    roles : dict
        The manifest's ``roles`` section, the single source of the above and of the channel
        names per role (see :meth:`channel`).
    parameters : mapping
        ``{name: default value}`` of the plant parameters, SI units.
    parameter_units : mapping
        ``{name: unit}``.
    channels : tuple of str
        Names of the recorded channels (state first, then auxiliary outputs).
    manifest : dict
        The full manifest written by the code generator.
    spec : smic.ModelSpec
        The description it was generated from (built-ins too).
    builtin : bool
        Linked into the core (False: a user model loaded by :func:`smic.compile_model`).
    library : str
        The shared library of a user model ("" for a built-in).
    contact_surfaces : dict
        The description's named contact surfaces (``environment.surface.name``).
    limits : mapping
        ``{coordinate: {"lower", "upper", "velocity", "effort"}}`` for the coordinates with
        limits (URDF ``<limit>`` or ``[[joints]] limits``): position [m or rad], speed [m/s or
        rad/s], actuator effort [N or N m]; a key not given is absent.  Empty for a model without
        any.
    """

    def __init__(self, core_model):
        self._core = core_model
        self.manifest = json.loads(core_model.manifest)
        mf = self.manifest
        self.name = mf["name"]
        self.doc = mf["doc"]
        self.coordinates = tuple(c["name"] for c in mf["coordinates"])
        self.coordinate_units = tuple(c["unit"] for c in mf["coordinates"])
        ny = mf["dims"]["ny"]
        self.ny, self.nq, self.m = ny, mf["dims"]["nq"], mf["dims"]["m"]
        self.nv = mf["dims"]["nv"]
        self.velocities = tuple(mf["velocities"])
        self.nslow = self.nv - ny
        self.roles = mf["roles"]
        self.flexible = tuple(f["coordinate"] for f in self.roles["flexible"])
        self.rigid = self.coordinates[ny:]
        self.task_rows = tuple(r["name"] for r in self.roles["task_rows"])
        self.task_units = tuple(r["unit"] for r in self.roles["task_rows"])
        self.task_angles = tuple(bool(r["angle"]) for r in self.roles["task_rows"])
        self.actuated = tuple(a["coordinate"] for a in self.roles["actuated"])
        self.ee_axes = tuple(self.roles["end_effector_axes"])
        #: (m, end-effector axes): the task force of a world force f is ``force_map @ f``
        self.force_map = tuple(tuple(float(v) for v in row) for row in mf["task"]["force_map"])
        self.limits = MappingProxyType({
            lim["coordinate"]: MappingProxyType({k: v for k, v in lim.items()
                                                 if k != "coordinate"})
            for lim in self.roles["limits"]})
        self.layouts = mf["layouts"]
        self._pentries = {e["name"]: e for e in self.layouts["p"]["entries"]}
        self.parameters = MappingProxyType({k: float(e["default"]) for k, e in self._pentries.items()})
        self.parameter_units = MappingProxyType({k: e["unit"] for k, e in self._pentries.items()})
        self.parameter_docs = MappingProxyType({k: e["doc"] for k, e in self._pentries.items()})
        ch = mf["channels"]
        self.channels = tuple(ch["state"]) + tuple(ch["aux"])
        self.channel_units = tuple(ch["state_units"]) + tuple(ch["aux_units"])
        self.functions = tuple(f["name"] for f in mf["functions"])
        self._fspec = {f["name"]: [(i["name"], int(i["size"])) for i in f["inputs"]]
                       for f in mf["functions"]}
        self.content_hash = mf["content_hash"]
        #: shared library of a user model ("" for a built-in)
        self.library = core_model.library
        #: instruction-set tier its stage functions run: "baseline", "x86-64-v3" or "x86-64-v4"
        #: (the same bits at every tier; SMIC_ISA caps it, docs/user-models.md)
        self.isa = core_model.isa
        self.builtin = _core.is_builtin_model(self.name) and not self.library

    @property
    def contact_surfaces(self) -> dict:
        """The description's named contact surfaces, ``{name: {normal, offset, stiffness,
        damping}}`` (``environment.surface.name`` in a config picks one)."""
        return {c["name"]: {k: v for k, v in c.items() if k != "name"}
                for c in self.roles["contact_surfaces"]}

    def channel(self, role: str, name: str | None = None) -> str:
        """The name of the recorded channel of ``role`` for member ``name``.

        Parameters
        ----------
        role : str
            A key of ``roles["channels"]``: per coordinate ``"coordinate"`` (q), per velocity
            ``"velocity"`` (v), per task row ``"error"``, ``"reference"``, ``"sliding"``,
            ``"compensator"``, ``"sliding_integral"``, per actuated coordinate ``"input"``, per
            end-effector axis ``"end_effector"``, per flexible coordinate ``"quasi_static"``;
            scalar roles ``"contact_force"``, ``"energy"``, ``"sigma_min"`` (no ``name``).
        name : str, optional
            The member (task row, coordinate, axis, ...); None for a scalar role.

        Returns
        -------
        str
            E.g. ``model.channel("error", "<task row>") == "e.<task row>"``.

        Raises
        ------
        ConfigError
            Unknown role, or a name the role has no channel for (the message lists the allowed
            ones).
        """
        table = self.roles["channels"]
        if role not in table:
            raise ConfigError(f"channel role = {role!r}: unknown{_suggest(role, table)}; "
                              f"allowed: {', '.join(table)}")
        members = table[role]
        if isinstance(members, str):  # a scalar channel
            if name is not None:
                raise ConfigError(f"channel {role!r}: a single channel ({members!r}), takes no "
                                  f"name, got {name!r}")
            return members
        if name not in members:
            raise ConfigError(f"channel {role!r}: name = {name!r} is not one of model "
                              f"{self.name}'s{_suggest(name, members)}; allowed: "
                              f"{', '.join(members)}")
        return members[name]

    @property
    def spec(self):
        """The description the model was generated from (:class:`smic.ModelSpec`)."""
        from smic_codegen.spec import ModelSpec

        if "spec" not in self.manifest:
            raise AttributeError(f"model {self.name} was generated without a description")
        return ModelSpec.from_dict(self.manifest["spec"])

    def __repr__(self):
        return f"<smic.Model {self.name!r}: X = [{', '.join(self.coordinates)}]>"

    # --- parameters ------------------------------------------------------------------------
    def check_parameter(self, name, value, field="plant"):
        """Validate one plant parameter value; return it as float."""
        if name not in self._pentries:
            raise ConfigError(f"{field}.{name}: unknown parameter of model {self.name}"
                              f"{_suggest(name, self._pentries)}; known: {', '.join(self._pentries)}")
        e = self._pentries[name]
        try:
            if isinstance(value, (str, bytes, bool, np.bool_)):
                raise TypeError  # "1.5" or True are not silently numbers
            v = float(value)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(f"{field}.{name} = {value!r}: expected a number [{e['unit']}]") from None
        if not np.isfinite(v):
            raise ConfigError(f"{field}.{name} = {v}: must be finite [{e['unit']}]")
        lo = e["minimum"]
        if lo is not None and (v <= lo if e["strict"] else v < lo):
            rel = ">" if e["strict"] else ">="
            raise ConfigError(f"{field}.{name} = {v}: must be {rel} {lo} {e['unit']} ({e['doc']})")
        return v

    def parameter_vector(self, params=None, field="plant") -> np.ndarray:
        """Pack ``{name: value}`` overrides on top of the defaults into the vector ``p`` (np,)."""
        if params is not None and not isinstance(params, Mapping):
            raise ConfigError(f"{field}: expected a mapping {{name: value}} of parameters of "
                              f"{self.name}, got {type(params).__name__}")
        vals = dict(self.parameters)
        for k, v in (params or {}).items():
            vals[k] = self.check_parameter(k, v, field)
        return np.array([vals[e["name"]] for e in self.layouts["p"]["entries"]], dtype=float)

    # --- generated functions ---------------------------------------------------------------
    def evaluate(self, function: str, *inputs):
        """Evaluate a generated function by name on dense inputs.

        Every input is a real array of the function's input size: a vector ``(n,)``, a column
        ``(n, 1)`` or, for size 1, a scalar.  Returns a list of 2-D arrays (one per output).  See
        ``codegen/CONVENTIONS.md``.

        Raises
        ------
        KeyError
            Unknown function name (the message lists the available ones), or a function of a
            variant group this library was built without (the message says how to build it).
        ConfigError
            Wrong number of inputs, wrong shape or a non-real dtype.
        """
        spec = self._fspec.get(function)
        if spec is None:
            variants = self.manifest.get("variants", {})
            for group, names in variants.get("groups", {}).items():
                if function in names:  # compiled on first use by the runs that call it
                    raise KeyError(
                        f"{function}: this library of model {self.name} was built without the "
                        f"variant group {group!r} ({', '.join(variants['built'])} only); "
                        f"smic.compile.ensure_functions({self.name!r}, [{function!r}]) or "
                        "smic.compile_model(spec, variants='all') builds it, or run a config "
                        "that needs it")
            return self._core.eval(function, [])  # KeyError listing the available functions
        if len(inputs) != len(spec):
            raise ConfigError(f"{function}: expected {len(spec)} inputs "
                              f"({', '.join(n for n, _ in spec)}), got {len(inputs)}")
        arrs = []
        for (iname, size), a in zip(spec, inputs):
            a = _real(f"{function}.{iname}", a)
            if not (a.shape == (size,) or a.shape == (size, 1) or (size == 1 and a.ndim == 0)):
                raise ConfigError(f"{function}: input {iname} must have {size} values (shape "
                                  f"({size},)), got shape {a.shape}")
            arrs.append(np.ascontiguousarray(a.ravel()))
        return self._core.eval(function, arrs)

    def _vec(self, name, value, n):
        a = _real(name, value)
        if a.shape != (n,):
            raise ConfigError(f"{name}: expected shape ({n},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{name}: values must be finite, got {a.tolist()}")
        return a

    def mass_matrix(self, q, params=None) -> np.ndarray:
        """Inertia matrix M(X), shape (nq, nq)."""
        return self.evaluate("M", self._vec("q", q, self.nq), self.parameter_vector(params))[0]

    def nonlinear_effects(self, q, qd, params=None) -> np.ndarray:
        """C(X, Xd) Xd + G(X), shape (nq,) (Pinocchio's ``nle``; no spring, damper or contact)."""
        return self.evaluate("nle", self._vec("q", q, self.nq), self._vec("qd", qd, self.nq),
                             self.parameter_vector(params))[0][:, 0]

    def velocity_map(self, q, params=None) -> np.ndarray:
        """``S(q)``, shape (nq, nv), with ``q' = S(q) v`` (identity for holonomic models)."""
        return self.evaluate("velocity_map", self._vec("q", q, self.nq),
                             self.parameter_vector(params))[0]

    def reduced_mass_matrix(self, q, params=None) -> np.ndarray:
        """Inertia matrix in the state velocities, ``S^T M S``, shape (nv, nv)."""
        return self.evaluate("M_v", self._vec("q", q, self.nq), self.parameter_vector(params))[0]

    def reduced_nonlinear_effects(self, q, v, params=None) -> np.ndarray:
        """``S^T (M S' v + C q' + G)`` in the state velocities, shape (nv,)."""
        return self.evaluate("nle_v", self._vec("q", q, self.nq), self._vec("v", v, self.nv),
                             self.parameter_vector(params))[0][:, 0]

    def coriolis_matrix(self, q, qd, params=None) -> np.ndarray:
        """Christoffel matrix C(X, Xd), shape (nq, nq) (damper excluded).

        Only models small enough to emit it have it (model 1); others raise ``KeyError`` — use
        :meth:`nonlinear_effects` (RNEA) instead."""
        return self.evaluate("C", self._vec("q", q, self.nq), self._vec("qd", qd, self.nq),
                             self.parameter_vector(params))[0]

    def gravity(self, q, params=None) -> np.ndarray:
        """Gravity generalized force G(X) = dV_g/dX, shape (nq,)."""
        return self.evaluate("gravity", self._vec("q", q, self.nq),
                             self.parameter_vector(params))[0][:, 0]

    def end_effector(self, q, params=None) -> np.ndarray:
        """End-effector position in the world frame, shape (dim_ee,) [m]."""
        return self.evaluate("fk_ee", self._vec("q", q, self.nq),
                             self.parameter_vector(params))[0][:, 0]

    def task(self, q, params=None) -> np.ndarray:
        """Task coordinates x_t(X), shape (m,)."""
        return self.evaluate("task", self._vec("q", q, self.nq),
                             self.parameter_vector(params))[0][:, 0]

    def task_jacobian(self, q, params=None) -> np.ndarray:
        """Task Jacobian d x_t / d Theta, shape (m, nslow)."""
        return self.evaluate("task_jacobian", self._vec("q", q, self.nq),
                             self.parameter_vector(params))[0]

    def fast_matrices(self, q, params=None):
        """``(H11, H12)``: partitions of ``M_v^-1 = (S^T M S)^-1`` (M^-1 for holonomic models),
        shapes (ny, ny) and (ny, nslow)."""
        return tuple(self.evaluate("fast_matrices", self._vec("q", q, self.nq),
                                   self.parameter_vector(params)))

    def energy(self, q, v, params=None, road=None) -> float:
        """Total energy T + V_g + V_s [J] at coordinates q (nq,) and state velocities v (nv,)
        (v = q' for holonomic models); road input u_r = 0 unless given as (3 ny,)."""
        road = np.zeros(3 * self.ny) if road is None else self._vec("road", road, 3 * self.ny)
        return float(self.evaluate("energy", self._vec("q", q, self.nq),
                                   self._vec("v", v, self.nv), road,
                                   self.parameter_vector(params))[0][0, 0])

    def static_equilibrium(self, q, params=None, contact_force=None, road=None, tol=1e-13,
                           maxiter=50) -> np.ndarray:
        """Return q with the flexible coordinates at static equilibrium for the given slow ones.

        Solves ``f_s(y - u_r) + G1(y, Theta) = Q_c1`` by Newton's method with the generated
        tangent stiffness (gravity stiffness by finite differences).

        Parameters
        ----------
        q : array (nq,)
            Start; its slow coordinates are kept.
        contact_force : array (ny,), optional
            Generalized contact force on y, Q_c1 (default 0).
        """
        p = self.parameter_vector(params)
        q = self._vec("q", q, self.nq).copy()
        road = np.zeros(3 * self.ny) if road is None else self._vec("road", road, 3 * self.ny)
        qc1 = (np.zeros(self.ny) if contact_force is None
               else self._vec("contact_force", contact_force, self.ny))
        zero = np.zeros(self.nv)
        for _ in range(maxiter):
            r = (self.evaluate("spring", q, zero, road, p)[0][:, 0]
                 + self.evaluate("gravity", q, p)[0][: self.ny, 0] - qc1)
            K = self.evaluate("stiffness", q, road, p)[0]
            # gravity stiffness dG1/dy (zero in model 1) by central differences
            h = 1e-7
            Kg = np.zeros((self.ny, self.ny))
            for j in range(self.ny):
                dq = np.zeros(self.nq)
                dq[j] = h
                Kg[:, j] = (self.evaluate("gravity", q + dq, p)[0][: self.ny, 0]
                            - self.evaluate("gravity", q - dq, p)[0][: self.ny, 0]) / (2 * h)
            step = np.linalg.solve(K + Kg, r)
            q[: self.ny] -= step
            if np.max(np.abs(step)) < tol:
                return q
        raise ConfigError(f"static equilibrium of {self.name} did not converge from q = {q.tolist()}")
