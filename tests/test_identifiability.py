"""The rank that ``generated/docs/identifiability_<robot>.md`` reports (eqs. 51-53): how many
combinations of the physical parameters theta determines at the description's defaults.

The report computes it in floating point (the SVD of d theta / d p, relative perturbations). Here
the same Jacobian is formed by SymPy in exact rational arithmetic at the same point (the defaults
are decimals), and its rank is taken over QQ: no tolerance at all. A fixed threshold of 1e-9 of
the largest singular value reported 31 for borinot and 53 for hextilt, whose exact ranks are 33
and 60 (their weakest identifiable directions lie at 3.6e-11 and 1.3e-11).
"""

import re

import pytest
import sympy as sp
from amgen.derive import derive_model
from amgen.derive.regressor import identifiability
from sympy.polys.matrices import DomainMatrix

from amgen import resources
from amgen.model.description import bundled_robots
from amgen.model.parameters import parameter_vector


@pytest.mark.parametrize("name", bundled_robots())
def test_the_reported_rank_is_the_exact_rank(name):
    model = derive_model(name)
    desc, syms, reg = model.description, model.symbols, model.regressor
    values = parameter_vector(desc, desc.defaults())
    point = {p: sp.Rational(str(v)) for p, v in zip(syms.parameters, values)}
    jacobian = reg.theta.jacobian(syms.parameters).xreplace(point)
    exact = DomainMatrix.from_Matrix(jacobian).convert_to(sp.QQ).rank()
    info = identifiability(reg, syms, values)
    assert info["rank"] == exact
    assert len(info["null_directions"]) == len(syms.parameters) - exact
    report = (resources.generated() / "docs" / f"identifiability_{desc.name}.md").read_text()
    assert re.search(rf"to theta has rank {exact} at the\n", report)
