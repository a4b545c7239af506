"""ANSYS .rst import on the modal example shipped in ansys-mapdl-reader (optional requirements-ansys.txt)."""

import numpy as np
import pytest

reader = pytest.importorskip("ansys.mapdl.reader", reason="optional: pip install -r requirements-ansys.txt")


def test_rst_example_imports_modal_set():
    from ansys.mapdl.reader import examples

    from imod.structure.fem_io import read_ansys_rst

    ms = read_ansys_rst(examples.rstfile)
    # published content of the example (docs/dependencies.md §2): 6 modes, 321 nodes
    np.testing.assert_allclose(ms.frequency_hz, [7366.5, 7366.5, 11504.9, 17285.7, 17285.7, 20137.2], rtol=1e-4)
    assert ms.node_ids.size == 321 and ms.shapes.shape == (3 * 321, 6)
    assert np.all(np.isfinite(ms.shapes)) and np.abs(ms.shapes).max() > 0
