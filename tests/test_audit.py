"""The derivation audit: every disagreement with the printed equations has an explanation."""

from amgen.derive import derive_model

from amgen.codegen.audit import audit_context


def test_audit_explains_every_disagreement():
    context = audit_context(derive_model("paper"))
    assert context["unexplained"] == 0, [
        d for d in context["disagreements"] if d["explanation"] == "UNEXPLAINED"
    ]
    by_equation = {(s["equation"], s["quantity"]): s["disagree"] for s in context["summary"]}
    # The equations the derivation reproduces exactly, and the typos the issue points at.
    for agreeing in [
        ("5", "xi_dot = J mu"),
        ("7", "p2"),
        ("8", "p3"),
        ("48, 50", "M"),
        ("48, 50", "g"),
        ("39", "tau_a"),
    ]:
        assert by_equation[agreeing] == 0, agreeing
    assert by_equation[("38", "tau_i")] == 1  # the sign in (38)
    assert by_equation[("48, 50", "C")] == 7  # G_fd instead of G_fb: the diagonal only
