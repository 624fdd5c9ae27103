"""The report's prose is computed from its numbers: a changed model changes the words."""

from wobblejax._reproduce import Claim, discussion_text

CLAIMS = [Claim("Impact peak, hard shoe (Fig. 2a)", "1353 N", "910 N", False), Claim("hard > soft", "hard > soft",
          "910 N vs 700 N", True)]  # fmt: skip


def test_prose_follows_the_numbers():
    text = discussion_text(CLAIMS, 910.0, 0.0087, None, 740.0, 736.0)
    assert "1 of 2 statements are met and 1 are not" in text
    assert "910 N at 8.7 ms: lower and much earlier" in text
    assert "Not met: Impact peak, hard shoe (Fig. 2a) (paper 1353 N, model 910 N)" in text
    assert "does not leave the ground" in text and "settles towards body weight" in text
    other = discussion_text([Claim(c.what, c.paper, c.model, True) for c in CLAIMS], 2100.0, 0.030, 0.301, 0.0, 736.0)
    assert "2 of 2 statements are met and 0 are not" in other
    assert "much higher and later" in other and "Not met" not in other and "Possible reasons" not in other
    assert "leaves the ground at 301 ms" in other and "does not leave" not in other
    assert "averages 500 N" in discussion_text(CLAIMS, 910.0, 0.0087, None, 500.0, 736.0)
