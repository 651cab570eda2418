"""The README's account of the sensitivity study says what paper/selected-constants.json and
data/ say: the points where the criterion holds and fails, the selected point, and its Tr levels."""

import re
from pathlib import Path

import pytest

from replication import sensitivity as S

ROOT = Path(__file__).resolve().parents[1]


def readme_answer() -> str:
    """The README's paragraph on the study's answer, on one line."""
    text = " ".join((ROOT / "README.md").read_text().split())
    start = text.find("Its answer:")
    assert start >= 0, "README.md lacks the paragraph on the sensitivity study's answer"
    return text[start:text.find("##", start)]


@pytest.fixture(scope="module")
def chosen():
    record = S.read_chosen(ROOT)
    if not record:
        pytest.skip("paper/selected-constants.json is not recorded yet")
    return record


def test_the_readme_names_the_points_where_the_criterion_holds_and_fails(chosen):
    answer = readme_answer()
    holds, fails = answer.split("It fails at", 1)
    named = lambda s: set(re.findall(r"\bp\d\d\b", s))
    assert named(holds) == {p for p, v in chosen["stage2"].items() if v["criterion"]} | {chosen["point"]}
    assert named(fails.split(".")[0]) == {p for p, v in chosen["stage2"].items() if not v["criterion"]}
    assert f"{chosen['point']}, is recorded" in answer


def test_the_readme_gives_the_selected_points_test_tr_as_the_data_does(chosen):
    t2 = S.stage2_table(ROOT / "data", [chosen["point"]])
    assert len(t2) == len(S.FULL_SEEDS)
    m = re.search(r"Tr of about ([\d,]+) per 1,000 at N_d = 0 and ([\d,]+) at N_d = 3", readme_answer())
    assert m, "README.md lacks the selected point's Tr levels"
    stated = [int(x.replace(",", "")) for x in m.groups()]
    assert stated == [round(t2["Tr0_test"].mean(), -2), round(t2["Tr3_test"].mean(), -2)]


def test_the_readme_gives_the_ablation_at_the_selected_point_as_the_data_does(chosen):
    t = S.ablation_table(ROOT / "data", [chosen["point"]]).set_index("arm")
    m = re.search(r"no reward at all give test Tr of ([\d,]+) and Ta/T of ([\d.]+), against ([\d,]+) and ([\d.]+) "
                  r"with the deception reward", readme_answer())
    assert m, "README.md lacks the ablation at the selected point"
    tr_none, tat_none, tr_dec, tat_dec = m.groups()
    assert int(tr_none.replace(",", "")) == round(t.loc["none", "Tr_test"])
    assert int(tr_dec.replace(",", "")) == round(t.loc["deception", "Tr_test"])
    assert (float(tat_none), float(tat_dec)) == (round(t.loc["none", "TaT_test"], 2), round(t.loc["deception", "TaT_test"], 2))
