"""Typed parameters of a telescope's structure model (config section ``telescopes.<T>.structure``).

One frozen dataclass per schema section, built by ``from_config`` with the schema's defaults
(:class:`imod.config.params.ConfigParams`): :class:`Structure` (the scalar keys of the section),
:class:`StructureModel` (the parametric frame, ``model``) with one :class:`BeamSection` per member family, or
:class:`StructureFEM` (an external FE model, ``fem``),
:class:`StructureTables` (I/O tables), :class:`WindLoadCase` (drag parameters per load case) and
:class:`Reduction` (model-reduction steps). :mod:`imod.pipeline.structure` builds them from the config slices.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from imod.config.params import ConfigParams, check
from imod.structure.beam import Section

MEMBER_FAMILIES = ("pier", "azimuth", "fork", "centerpiece", "m1_cell", "m1_glass", "m1_support", "m3_tower",
                   "serrurier", "top_ring", "spider")


class _OptionalKeys(ConfigParams):
    """Keys of ``OPTIONAL`` have no schema default: absent from the slice, they are None (no value)."""

    OPTIONAL: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def from_config(cls, slice_: Mapping[str, Any] | None = None, **overrides: Any):
        """Build from a config slice (schema defaults for absent keys; absent optional keys None).

        Parameters
        ----------
        slice_ : mapping, optional
            The section's config.
        **overrides
            Values that replace the slice's.

        Returns
        -------
        ConfigParams
        """
        given = dict(slice_ or {})
        absent = {k: None for k in cls.OPTIONAL if k not in given and k not in overrides}
        return super().from_config(given, **absent, **overrides)


@dataclass(frozen=True)
class BeamSection(_OptionalKeys):
    """Cross-section and material of one member family (``structure.model.sections.<family>``).

    Parameters
    ----------
    shape : str
        ``"tube"`` (needs ``outer_diameter_m``, ``wall_m``) or ``"rectangle"`` (needs ``width_m``, ``height_m``).
    outer_diameter_m, wall_m : float or None
        Tube outer diameter and wall thickness [m].
    width_m, height_m : float or None
        Rectangle width (local y) and height (local z) [m].
    youngs_modulus_pa : float
        Young's modulus [Pa].
    density_kg_m3 : float
        Material density [kg/m3].
    poisson : float
        Poisson ratio.
    """

    SECTION: ClassVar[str] = "telescopes.*.structure.model.sections.*"
    OPTIONAL: ClassVar[tuple[str, ...]] = ("outer_diameter_m", "wall_m", "width_m", "height_m")

    shape: str
    outer_diameter_m: float | None
    wall_m: float | None
    width_m: float | None
    height_m: float | None
    youngs_modulus_pa: float
    density_kg_m3: float
    poisson: float

    def __post_init__(self):
        self.check_finite()
        s = self.SECTION
        check(self.shape in ("tube", "rectangle"), s, "shape", self.shape, "'tube' or 'rectangle'")
        needed = ("outer_diameter_m", "wall_m") if self.shape == "tube" else ("width_m", "height_m")
        for key in needed:
            v = getattr(self, key)
            check(v is not None and v > 0, s, key, v, f"a value > 0 for shape {self.shape!r}")
        for key in ("youngs_modulus_pa", "density_kg_m3"):
            check(getattr(self, key) > 0, s, key, getattr(self, key), "a value > 0")
        check(0 <= self.poisson <= 0.5, s, "poisson", self.poisson, "0 <= value <= 0.5")

    def section(self) -> Section:
        """The beam cross-section (:class:`imod.structure.beam.Section`)."""
        if self.shape == "tube":
            return Section.tube(self.outer_diameter_m, self.wall_m, youngs_modulus_pa=self.youngs_modulus_pa,
                                density_kg_m3=self.density_kg_m3, poisson=self.poisson)
        return Section.rectangle(self.width_m, self.height_m, youngs_modulus_pa=self.youngs_modulus_pa,
                                 density_kg_m3=self.density_kg_m3, poisson=self.poisson)


@dataclass(frozen=True)
class StructureModel(ConfigParams):
    """Parametric 3-D frame + lumped-mass telescope (``structure.model``; :mod:`imod.structure.telescope`).

    Parameters
    ----------
    elements_per_member, azimuth_nodes, ring_nodes, m1_rings, m1_nodes_per_ring : int
        Mesh density: beam elements per member, nodes around the pier / azimuth rings, nodes around the
        centerpiece and top ring (Serrurier bays), rings of M1 surface nodes, nodes on the outer M1 ring.
    altitude_axis_height_m, pier_radius_m, pier_height_m, platform_height_m, fork_half_width_m : float
        Altitude-axis height, pier / azimuth-track radius, pier height, azimuth-platform height, altitude-bearing
        distance from the azimuth axis [m].
    centerpiece_radius_m, m1_diameter_m, m1_radius_of_curvature_m, m1_below_axis_m, m1_cell_depth_m : float
        Centerpiece ring radius, M1 diameter, M1 vertex radius of curvature, M1 vertex below the altitude axis
        along the tube, M1 cell grid below the M1 surface [m].
    m3_above_m1_m, m3_radius_m, top_ring_radius_m, top_ring_above_m1_m, m2_above_m1_m, m2_diameter_m : float
        M3 centre above the M1 vertex, radius of the M3 surface nodes, top ring radius, top ring above the M1
        vertex, M2 vertex above the M1 vertex, M2 diameter [m].
    m1_mass_kg, m1_cell_mass_kg, m2_mass_kg, m2_unit_mass_kg, m3_mass_kg : float
        M1, lumped M1 cell, M2 mirror, M2 unit (hexapod, housing), M3 and mount masses [kg].
    centerpiece_mass_kg, top_ring_mass_kg, fork_mass_kg, azimuth_mass_kg : float
        Lumped centerpiece, top ring, fork + bearings and azimuth-platform masses [kg].
    sections : mapping of str -> BeamSection
        One section per member family (:data:`MEMBER_FAMILIES`); mappings are built into :class:`BeamSection`.
    """

    SECTION: ClassVar[str] = "telescopes.*.structure.model"

    elements_per_member: int
    azimuth_nodes: int
    ring_nodes: int
    m1_rings: int
    m1_nodes_per_ring: int
    altitude_axis_height_m: float
    pier_radius_m: float
    pier_height_m: float
    platform_height_m: float
    fork_half_width_m: float
    centerpiece_radius_m: float
    m1_diameter_m: float
    m1_radius_of_curvature_m: float
    m1_below_axis_m: float
    m1_cell_depth_m: float
    m3_above_m1_m: float
    m3_radius_m: float
    top_ring_radius_m: float
    top_ring_above_m1_m: float
    m2_above_m1_m: float
    m2_diameter_m: float
    m1_mass_kg: float
    m1_cell_mass_kg: float
    m2_mass_kg: float
    m2_unit_mass_kg: float
    m3_mass_kg: float
    centerpiece_mass_kg: float
    top_ring_mass_kg: float
    fork_mass_kg: float
    azimuth_mass_kg: float
    sections: Mapping[str, BeamSection]

    def __post_init__(self):
        sections = {k: v if isinstance(v, BeamSection) else BeamSection.from_config(v)
                    for k, v in dict(self.sections).items()}
        object.__setattr__(self, "sections", sections)
        self.check_finite()
        s = self.SECTION
        missing = [k for k in MEMBER_FAMILIES if k not in sections]
        check(not missing, s, "sections", sorted(sections), f"sections for every member family (missing {missing})")
        for key, low in (("elements_per_member", 2), ("azimuth_nodes", 6), ("ring_nodes", 4), ("m1_rings", 1),
                         ("m1_nodes_per_ring", 6)):
            v = getattr(self, key)
            check(isinstance(v, int) and not isinstance(v, bool) and v >= low, s, key, v, f"an integer >= {low}")
        for key in ("altitude_axis_height_m", "pier_radius_m", "m1_diameter_m", "m1_radius_of_curvature_m",
                    "m1_mass_kg", "m2_mass_kg", "m3_mass_kg"):
            check(getattr(self, key) > 0, s, key, getattr(self, key), "a value > 0")

    def beam_sections(self) -> dict[str, Section]:
        """The beam cross-section of every member family."""
        return {k: v.section() for k, v in self.sections.items()}


@dataclass(frozen=True)
class StructureTables(ConfigParams):
    """I/O definition tables of the SMI (``structure.tables``; formats in :mod:`imod.structure.smi`).

    Parameters
    ----------
    loads : str
        Load sets P_L (``load_set,node_id,dof,weight``).
    mirrors : str
        Mirror surface nodes of the best-fit rigid-body outputs (``mirror,node_id,weight``).
    virtual_nodes : str
        RBE3-like virtual nodes; empty: none.
    outputs : str
        Extra outputs (``output,source,dof``); empty: none.
    """

    SECTION: ClassVar[str] = "telescopes.*.structure.tables"

    loads: str
    mirrors: str
    virtual_nodes: str
    outputs: str

    def __post_init__(self):
        for key in ("loads", "mirrors"):
            check(isinstance(getattr(self, key), str) and getattr(self, key) != "", self.SECTION, key,
                  getattr(self, key), "a table path")


@dataclass(frozen=True)
class WindLoadCase(_OptionalKeys):
    """Quasi-steady drag of one wind load case (``structure.wind_load_cases.<set>``).

    Parameters
    ----------
    drag_coefficient : float
        Drag coefficient C_d.
    area_m2 : float
        Effective area normal to the wind [m2].
    mean_speed_m_s, turbulence_intensity, length_scale_m : float or None
        Overrides of the site ``wind`` section's values for this load case (None: the site's).
    """

    SECTION: ClassVar[str] = "telescopes.*.structure.wind_load_cases.*"
    OPTIONAL: ClassVar[tuple[str, ...]] = ("mean_speed_m_s", "turbulence_intensity", "length_scale_m")

    drag_coefficient: float
    area_m2: float
    mean_speed_m_s: float | None
    turbulence_intensity: float | None
    length_scale_m: float | None

    def __post_init__(self):
        self.check_finite()
        for key in ("drag_coefficient", "area_m2"):
            check(getattr(self, key) > 0, self.SECTION, key, getattr(self, key), "a value > 0")
        for key in self.OPTIONAL:
            v = getattr(self, key)
            check(v is None or v > 0, self.SECTION, key, v, "a value > 0 or absent")


@dataclass(frozen=True)
class Reduction(ConfigParams):
    """Model-reduction steps (``structure.reduction``; :mod:`imod.structure.reduction`), each recorded.

    Parameters
    ----------
    remove_modes : list of int
        1-based modes removed manually.
    max_frequency_hz : float or None
        Drop modes above [Hz]; None: keep.
    effective_mass_target : float or None
        Keep the lowest modes until this cumulative effective-mass fraction in x, y, z; None: off.
    balanced_truncation : bool
        Balanced truncation of the elastic part.
    order : int or None
        Kept elastic states; None: from ``error_bound_relative``.
    error_bound_relative : float
        Truncate while 2 sum(sigma_truncated) <= this x sigma_1.
    dc_correction : bool
        Singular perturbation (static gain kept) instead of plain truncation.
    rigid_frequency_hz : float
        Modes below this are rigid-body/integrator modes, split off and kept [Hz].
    check_max_frequency_hz : float or None
        Upper end of the quality-check frequency grid; None: 1.5 x the highest mode [Hz].
    bode_channels : list of [str, str]
        ``[input, output]`` pairs plotted full vs reduced.
    psd_outputs : list of str
        Outputs in the PSD comparison figures.
    """

    SECTION: ClassVar[str] = "telescopes.*.structure.reduction"

    remove_modes: list[int]
    max_frequency_hz: float | None
    effective_mass_target: float | None
    balanced_truncation: bool
    order: int | None
    error_bound_relative: float
    dc_correction: bool
    rigid_frequency_hz: float
    check_max_frequency_hz: float | None
    bode_channels: list[list[str]]
    psd_outputs: list[str]

    def __post_init__(self):
        self.check_finite()
        s = self.SECTION
        check(all(isinstance(m, int) and m >= 1 for m in self.remove_modes), s, "remove_modes", self.remove_modes,
              "1-based mode numbers")
        for key in ("max_frequency_hz", "check_max_frequency_hz"):
            v = getattr(self, key)
            check(v is None or v > 0, s, key, v, "a value > 0 or null")
        v = self.effective_mass_target
        check(v is None or 0 < v <= 1, s, "effective_mass_target", v, "0 < value <= 1 or null")
        check(self.order is None or (isinstance(self.order, int) and self.order >= 1), s, "order", self.order,
              "an integer >= 1 or null")
        check(0 < self.error_bound_relative <= 1, s, "error_bound_relative", self.error_bound_relative,
              "0 < value <= 1")
        check(0 < self.rigid_frequency_hz <= 1, s, "rigid_frequency_hz", self.rigid_frequency_hz, "0 < value <= 1")
        check(all(len(c) == 2 for c in self.bode_channels), s, "bode_channels", self.bode_channels,
              "[input, output] pairs")


@dataclass(frozen=True)
class Structure(ConfigParams):
    """Scalar keys of a telescope's ``structure`` section; its sub-sections have their own objects
    (:class:`StructureModel` or :class:`StructureFEM`, :class:`StructureTables`, :class:`WindLoadCase`,
    :class:`Reduction`).

    Parameters
    ----------
    altitude_deg : float
        Tube altitude angle the model is built at [deg].
    fem_format : str
        Format of the FE export written and imported by the pipeline (``"matrix_market"``).
    n_modes : int
        Modes imported into the full plant.
    damping_ratio : float
        Modal damping ratio zeta.
    sample_rate_hz : float
        Sampling rate of the zero-order-hold discrete plant [Hz].
    """

    SECTION: ClassVar[str] = "telescopes.*.structure"
    IGNORED: ClassVar[frozenset[str]] = frozenset({"model", "fem", "tables", "wind_load_cases", "reduction"})

    altitude_deg: float
    fem_format: str
    n_modes: int
    damping_ratio: float
    sample_rate_hz: float

    def __post_init__(self):
        self.check_finite()
        s = self.SECTION
        check(0 <= self.altitude_deg <= 90, s, "altitude_deg", self.altitude_deg, "0 <= value <= 90")
        check(self.fem_format == "matrix_market", s, "fem_format", self.fem_format, "'matrix_market'")
        check(isinstance(self.n_modes, int) and self.n_modes >= 1, s, "n_modes", self.n_modes, "an integer >= 1")
        check(0 < self.damping_ratio <= 0.5, s, "damping_ratio", self.damping_ratio, "0 < value <= 0.5")
        check(self.sample_rate_hz > 0, s, "sample_rate_hz", self.sample_rate_hz, "a value > 0")

    @property
    def dt_s(self) -> float:
        """Sample interval of the discrete plant [s]."""
        return 1.0 / self.sample_rate_hz


#: file-name endings and the FE format they imply (``structure.fem.format`` absent)
FEM_EXTENSIONS = {".uff": "uff", ".unv": "uff", ".rst": "ansys_rst", ".mtx": "matrix_market", ".nc": "netcdf"}
#: formats whose files hold the modes themselves (no eigen-solution); the others hold K and M
FEM_MODE_FORMATS = ("uff", "ansys_rst", "netcdf")


@dataclass(frozen=True)
class StructureFEM(_OptionalKeys):
    """External FE model (``structure.fem``) read by the modal stage in place of the parametric frame.

    Parameters
    ----------
    file : str
        The FE file: UFF (``.uff``/``.unv``, datasets 15/2411 nodes and 55 normal modes), ANSYS binary result
        (``.rst``), netCDF general format (``.nc``), or the stiffness file ``<prefix>.K.mtx`` of a Matrix Market
        set (``<prefix>.M.mtx``, ``<prefix>.nodes.csv``, ``<prefix>.dofs.csv``; :mod:`imod.structure.fem_io`).
    format : str or None
        ``uff``, ``ansys_rst``, ``matrix_market`` or ``netcdf``; None: inferred from the extension of ``file``
        (:data:`FEM_EXTENSIONS`).
    units : str
        Units of the file: ``SI`` (m, kg, s; N/m, N m/rad) is the only system accepted.
    mode_count : int or None
        Number of modes the file holds, declared by the user; required for the formats with modes
        (:data:`FEM_MODE_FORMATS`): a file cut at a dataset boundary is otherwise indistinguishable from a whole one.
    mass_matrix : str
        Matrix Market mass matrix ``<prefix>.M.mtx`` (DOF map ``<prefix>.dofs.csv``) of a file with modes: the
        modes are checked M-orthonormal against it and the participation factors come from it; empty: none.
    groups : str
        JSON file of named node lists (``{"M1": [1000, ...], ...}``); empty: none (Matrix Market: the set's
        ``<prefix>.groups.json`` when it exists).
    """

    SECTION: ClassVar[str] = "telescopes.*.structure.fem"
    OPTIONAL: ClassVar[tuple[str, ...]] = ("format", "mode_count")

    file: str
    format: str | None
    units: str
    mode_count: int | None
    mass_matrix: str
    groups: str

    def __post_init__(self):
        s = self.SECTION
        check(isinstance(self.file, str) and self.file != "", s, "file", self.file, "a file path")
        fmt = self.format
        if fmt is None:
            ext = self.file[self.file.rfind("."):].lower() if "." in self.file else ""
            fmt = FEM_EXTENSIONS.get(ext)
            check(fmt is not None, s, "format", None, f"a format, or a file whose extension is one of "
                  f"{sorted(FEM_EXTENSIONS)} (file {self.file!r} has {ext or 'no extension'!r})")
            object.__setattr__(self, "format", fmt)
        check(fmt in ("uff", "ansys_rst", "matrix_market", "netcdf"), s, "format", fmt,
              "one of uff, ansys_rst, matrix_market, netcdf")
        check(fmt != "matrix_market" or self.file.endswith(".K.mtx"), s, "file", self.file,
              "the stiffness file <prefix>.K.mtx of a Matrix Market set")
        check(self.units == "SI", s, "units", self.units, "'SI' (m, kg, s)")
        mc = self.mode_count
        check(mc is None or (isinstance(mc, int) and not isinstance(mc, bool) and mc >= 1), s, "mode_count", mc,
              "an integer >= 1")
        check(fmt not in FEM_MODE_FORMATS or mc is not None, s, "mode_count", mc,
              f"the number of modes the {fmt} file holds (a file cut at a dataset boundary loses modes silently)")

    @property
    def holds_modes(self) -> bool:
        """True when the file holds the modes (UFF 55, ANSYS .rst, netCDF); False for a K/M set."""
        return self.format in FEM_MODE_FORMATS

    @property
    def prefix(self) -> str:
        """Matrix Market set prefix (``file`` without ``.K.mtx``); the file itself for the other formats."""
        return self.file[: -len(".K.mtx")] if self.format == "matrix_market" else self.file

    def input_files(self) -> list[str]:
        """Every file the modal stage reads (the rule's inputs), relative as configured."""
        if self.format == "matrix_market":
            out = [self.prefix + e for e in (".K.mtx", ".M.mtx", ".nodes.csv", ".dofs.csv")]
        else:
            out = [self.file]
        if self.mass_matrix:
            out += [self.mass_matrix, mass_dof_map(self.mass_matrix)]
        if self.groups:
            out.append(self.groups)
        return out


def mass_dof_map(mass_matrix: str) -> str:
    """DOF map ``<prefix>.dofs.csv`` of a mass-matrix file ``<prefix>.M.mtx``.

    Parameters
    ----------
    mass_matrix : str
        Path of the Matrix Market mass matrix, ending ``.M.mtx``.

    Returns
    -------
    str
    """
    stem = mass_matrix[: -len(".M.mtx")] if mass_matrix.endswith(".M.mtx") else mass_matrix.rsplit(".", 1)[0]
    return stem + ".dofs.csv"
