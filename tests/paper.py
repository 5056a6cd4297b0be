"""The paper's scenario as the agent asks it: the four questions at once, one grouped question."""

PARTS = ["the L block is always stationary", "the T block is always moving",
         "the T block is always about the same distance from the L block",
         "the T block always moves in the same direction relative to the L block"]


def paper_parts(theme: str = "red", landmark: str = "green") -> list[str]:
    """The paper's four patterns as the agent says them, T the theme's colour and L the landmark's."""
    return [p.replace("T block", f"{theme} block").replace("L block", f"{landmark} block") for p in PARTS]


def paper_group(theme: str = "red", landmark: str = "green", concept: str = "around") -> str:
    """The grouped question the paper's scenario opens with."""
    a, b, c, d = paper_parts(theme, landmark)
    t = f"the {theme} block"
    return (f"So {concept} means: {a}, and {t} {b[len(t) + 1:]}, {c[len(t) + 1:]} and {d[len(t) + 1:]}. "
            "Is that right?")
