"""The robot's spoken domain: text normalisation, the command corpus, n-gram LM and JSGF grammars.

Recognisers decode far better when they only expect what people say to this robot. This
module builds that expectation from

- the HuRIC command sentences (normalised, shipped as ``models/huric_en_lm_corpus.txt`` and
  rebuilt from the corpus by ``python -m dialogue.asr.domain --corpus ../shared/data/huric/en``),
- the object and place names of the current semantic map (``extra_names``), put into command
  templates ("bring me the {name}", "go to the {name}") so they get n-gram context,
- what operators say to the console that HuRIC has no sentence for (:data:`OPERATOR_PHRASES`:
  "hello", "stop", "look left", "what time is it"; with a name: "tell me where the {name} is"),
  which the dialogue manager answers,
- what was said in this home (``extra_sentences``: the sentences of the console's command labels,
  so a command an operator labelled once, after it was misheard, is expected the next time),

as an ARPA trigram (``pocketsphinx.lm.ArpaBoLM``, Katz back-off with a fixed discount) and a
pronunciation dictionary cut down to those words (CMUdict, plus ``models/extra_pronunciations.txt``
and compound splitting for words CMUdict lacks). Words with no pronunciation are dropped and
reported, never guessed silently.

:func:`normalize_text` is also what WER is scored on: lower case, digits spelled out,
punctuation dropped, HuRIC's split contractions ("do n't") joined.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

__all__ = [
    "COMMAND_TEMPLATES",
    "CORPUS_FILE",
    "NAMES_FILE",
    "NUMBERS",
    "NUMBER_TEMPLATES",
    "OPERATOR_PHRASES",
    "OPERATOR_TEMPLATES",
    "DomainModel",
    "build_domain_model",
    "build_jsgf",
    "corpus_sentences",
    "load_dictionary",
    "normalize_text",
    "number_to_words",
]

MODELS_DIR = Path(__file__).parent / "models"
CORPUS_FILE = MODELS_DIR / "huric_en_lm_corpus.txt"
NAMES_FILE = MODELS_DIR / "huric_en_map_names.txt"
EXTRA_PRONUNCIATIONS_FILE = MODELS_DIR / "extra_pronunciations.txt"

#: Templates that give each map name ("{name}") n-gram context; "{place}" is a second name.
COMMAND_TEMPLATES: tuple[str, ...] = (
    "bring me the {name}",
    "bring the {name} to the {place}",
    "take the {name}",
    "take the {name} from the {place}",
    "put the {name} on the {place}",
    "go to the {name}",
    "move to the {name}",
    "find the {name}",
    "where is the {name}",
    "look for the {name}",
    "follow the {name}",
    "the {name} is in the {place}",
)

#: What operators say with a name that HuRIC has no sentence for (the dialogue manager answers).
OPERATOR_TEMPLATES: tuple[str, ...] = (
    "tell me where the {name} is",
    "tell me what is on the {name}",
    "go to the {name} and tell me what is there",
    "go to the {name} and then to the {place}",
    "where did you put the {name}",
    "the {name}",  # the answer to "Which can do you mean: ...?"
    "i would like the {name}",
    "can i have the {name}",
    "show me the {name}",  # leads the user there (dialogue.manager.show_request)
    "show me where the {name} is",
)

#: Whole utterances operators say to the console that HuRIC has no sentence for.
OPERATOR_PHRASES: tuple[str, ...] = (
    "hello", "hello robot", "hi", "good morning", "thank you", "thanks", "goodbye",
    "how are you", "what can you do", "help", "who are you", "what is your name", "what time is it",
    "stop", "stop it", "cancel that", "wait here", "come here", "follow me",
    "look left", "look right", "look to the left", "look to the right", "look behind you",
    "look around", "what do you see", "what is here", "where are you", "who is in the room",
    "is this the kitchen", "how many chairs are there",
    "what are you holding", "put it back",
    # needs and wishes, and kinds of things ("Shall I bring you something to drink?")
    "i am thirsty", "i am hungry", "i am bored", "bring me something to drink", "bring me something to eat",
    "bring me something to read", "i would like something to drink", "can i have something to eat",
    "i am so thirsty", "i am very hungry", "i would like a drink", "i would like a snack",
    # the map as a whole
    "what rooms are there", "which rooms do you know", "which places do you know", "what objects do you know",
    "what things do you know", "what can you bring me", "what can you get me",
    # the robot's task, and its last reply
    "what are you doing", "are you busy", "are you done", "what did you say", "pardon", "say that again",
    # answers to the robot's questions ("Do you mean the water bottle?", "Which can do you mean?")
    "yes", "yes please", "no", "no thanks", "never mind", "nothing", "forget it",
    "the red one", "the blue one", "the yellow one", "the green one", "the white one", "the black one",
    "the grey one", "the big one", "the small one", "the first one", "the other one",
)  # fmt: skip

#: How numbers are said to the robot (angles, distances, counts); "{n}" is a spelled number.
NUMBER_TEMPLATES: tuple[str, ...] = (
    "turn left by {n} degrees",
    "turn right by {n} degrees",
    "rotate {n} degrees",
    "move forward {n} meters",
    "go back {n} meters",
    "bring me {n} bottles",
)
NUMBERS: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 15, 20, 30, 45, 60, 90, 120, 180, 270, 360)

_ONES = [
    "zero",
    "one",
    "two",
    "three",
    "four",
    "five",
    "six",
    "seven",
    "eight",
    "nine",
    "ten",
    "eleven",
    "twelve",
    "thirteen",
    "fourteen",
    "fifteen",
    "sixteen",
    "seventeen",
    "eighteen",
    "nineteen",
]
_TENS = ["_", "_", "twenty", "thirty", "forty", "fifty", "sixty", "seventy", "eighty", "ninety"]
_CLITICS = ("n't", "'s", "'d", "'m", "'re", "'ll", "'ve")


def number_to_words(n: int) -> str:
    """Spell a non-negative integer below one million in words ("180" -> "one hundred eighty")."""
    if n < 0 or n >= 1_000_000:
        raise ValueError(f"number out of range: {n}")
    if n < 20:
        return _ONES[n]
    if n < 100:
        tens, ones = divmod(n, 10)
        return _TENS[tens] + ("" if ones == 0 else " " + _ONES[ones])
    if n < 1000:
        hundreds, rest = divmod(n, 100)
        return _ONES[hundreds] + " hundred" + ("" if rest == 0 else " " + number_to_words(rest))
    thousands, rest = divmod(n, 1000)
    return number_to_words(thousands) + " thousand" + ("" if rest == 0 else " " + number_to_words(rest))


def _spell_number(match: re.Match[str]) -> str:
    digits = match.group(0)
    return (
        f" {number_to_words(int(digits))} " if len(digits) <= 6 else " ".join(_ONES[int(d)] for d in digits)
    )


def normalize_text(text: str) -> str:
    """Lower-case words separated by single spaces: digits spelled out, punctuation dropped,
    ``_``/``-`` as spaces, split contractions joined ("do n't" -> "don't"). Used for LM text
    and for scoring WER."""
    s = text.lower().replace("’", "'")
    s = re.sub(r"[_\-/]", " ", s)
    s = re.sub(r"\d+", _spell_number, s)
    s = re.sub(r"[^a-z' ]", " ", s)
    for clitic in _CLITICS:
        s = re.sub(rf"\s+{clitic}\b", clitic, s)
    words = [w.strip("'") if w not in _CLITICS else w for w in s.split()]
    return " ".join(w for w in words if w)


def corpus_sentences(path: Path = CORPUS_FILE) -> list[str]:
    """The shipped (or a given) LM corpus: one normalised sentence per line, blank lines skipped."""
    lines = (line.strip() for line in path.read_text(encoding="utf-8").splitlines())
    return [line for line in lines if line and not line.startswith("#")]


@lru_cache(maxsize=4)
def load_dictionary(path: str | None = None) -> dict[str, tuple[str, ...]]:
    """Word -> pronunciations (ARPAbet, space-separated) from CMUdict (pocketsphinx's by default)
    merged with the shipped extra pronunciations."""
    if path is None:
        from pocketsphinx import get_model_path

        path = str(Path(get_model_path()) / "en-us" / "cmudict-en-us.dict")
    prons: dict[str, list[str]] = {}
    for file in (Path(path), EXTRA_PRONUNCIATIONS_FILE):
        if not file.is_file():
            continue
        for line in file.read_text(encoding="utf-8", errors="replace").splitlines():
            parts = line.split()
            if len(parts) < 2 or line.startswith(";;;"):
                continue
            word = parts[0].split("(")[0].lower()
            phones = " ".join(p for p in parts[1:] if not p.startswith("#"))
            if phones and phones not in prons.setdefault(word, []):
                prons[word].append(phones)
    return {w: tuple(p) for w, p in prons.items()}


def _pronounce(word: str, dictionary: dict[str, tuple[str, ...]]) -> tuple[str, ...]:
    """Pronunciations of a word: from the dictionary, or of a split into two known words
    ("bedstand" -> "bed" + "stand"); () when neither works."""
    if word in dictionary:
        return dictionary[word]
    for cut in range(len(word) - 2, 1, -1):
        left, right = word[:cut], word[cut:]
        if left in dictionary and right in dictionary and len(right) >= 2:
            return (dictionary[left][0] + " " + dictionary[right][0],)
    return ()


@dataclass(frozen=True)
class DomainModel:
    """A domain LM as ARPA text, its pronunciation dictionary (dict-file text) and what was left out.

    `sentences` is the normalised training text; `unpronounceable` the words dropped from it.
    """

    arpa: str
    dictionary: str
    words: tuple[str, ...]
    sentences: tuple[str, ...] = field(repr=False)
    unpronounceable: tuple[str, ...] = ()


def _template_sentences(names: Sequence[str], *, operator: bool = True) -> list[str]:
    templates = COMMAND_TEMPLATES + OPERATOR_TEMPLATES if operator else COMMAND_TEMPLATES
    out: list[str] = []
    for i, name in enumerate(names):
        place = names[(i + 1) % len(names)]
        out.extend(t.format(name=name, place=place) for t in templates)
    return out


def build_domain_model(
    extra_names: Iterable[str] = (),
    *,
    sentences: Iterable[str] | None = None,
    extra_sentences: Iterable[str] = (),
    corpus_names: bool = False,
    exclude: Iterable[str] = (),
    dictionary_path: str | None = None,
    discount_mass: float = 0.3,
    operator_phrases: bool = True,
) -> DomainModel:
    """Build the trigram LM and dictionary of the robot's domain.

    `sentences` defaults to the shipped HuRIC corpus; `extra_names` (the semantic map's objects and
    places, e.g. "coffee mug", "living room") are added through :data:`COMMAND_TEMPLATES`, and so
    are the names in HuRIC's semantic maps when `corpus_names` is true;
    `exclude` removes sentences (after normalisation) so a benchmark can hold them out.
    `extra_sentences` (the console's command labels: what was said in this home) join the LM
    after `exclude` has applied, so a benchmark can hold a sentence out of the corpus and add it
    back as a label.
    `operator_phrases`: also :data:`OPERATOR_PHRASES` and :data:`OPERATOR_TEMPLATES` (what
    operators say that HuRIC has no sentence for).
    """
    base = corpus_sentences() if sentences is None else [normalize_text(s) for s in sentences]
    all_names = list(extra_names) + (corpus_sentences(NAMES_FILE) if corpus_names else [])
    names = sorted({n for n in (normalize_text(x) for x in all_names) if n})
    held_out = {normalize_text(s) for s in exclude}
    lines = [s for s in base if s]
    if names:
        lines.extend(_template_sentences(names, operator=operator_phrases))
    lines.extend(t.format(n=number_to_words(n)) for t in NUMBER_TEMPLATES for n in NUMBERS)
    if operator_phrases:
        lines.extend(normalize_text(p) for p in OPERATOR_PHRASES)
    lines = [s for s in lines if s not in held_out]  # held out of templates too
    lines.extend(s for s in (normalize_text(x) for x in extra_sentences) if s)
    if not lines:
        raise ValueError("the domain LM needs at least one sentence")
    dictionary = load_dictionary(dictionary_path)
    prons: dict[str, tuple[str, ...]] = {}
    dropped: set[str] = set()
    kept_lines = []
    for line in lines:
        words = []
        for w in line.split():
            if w not in prons and w not in dropped:
                p = _pronounce(w, dictionary)
                if p:
                    prons[w] = p
                else:
                    dropped.add(w)
            if w in prons:
                words.append(w)
        if words:
            kept_lines.append(" ".join(words))
    from pocketsphinx.lm import ArpaBoLM

    lm = ArpaBoLM(text="\n".join(kept_lines) + "\n", add_start=True, discount_mass=discount_mass)
    lm.compute()
    import io

    buf = io.StringIO()
    lm.write(buf)
    dict_lines = []
    for w in sorted(prons):
        for k, phones in enumerate(prons[w]):
            dict_lines.append(f"{w} {phones}" if k == 0 else f"{w}({k + 1}) {phones}")
    return DomainModel(
        arpa=buf.getvalue(),
        dictionary="\n".join(dict_lines) + "\n",
        words=tuple(sorted(prons)),
        sentences=tuple(kept_lines),
        unpronounceable=tuple(sorted(dropped)),
    )


def build_jsgf(phrases: Iterable[str], *, name: str = "commands") -> str:
    """A JSGF grammar accepting exactly one of `phrases` (normalised; e.g. "go", "stop", ...)."""
    alts = sorted({normalize_text(p) for p in phrases} - {""})
    if not alts:
        raise ValueError("a grammar needs at least one phrase")
    return f"#JSGF V1.0;\ngrammar {name};\npublic <{name}> = {' | '.join(alts)};\n"


_HEADER = "# {what}; built by\n# python -m dialogue.asr.domain --corpus ../shared/data/huric/en\n"


def write_corpus_files(corpus_dirs: Sequence[Path], *, out_dir: Path = MODELS_DIR) -> tuple[int, int]:
    """Write the normalised HuRIC sentences and map names (sorted, deduplicated) under `out_dir`;
    returns (sentences, names)."""
    from dialogue.huric import read_corpus

    examples = read_corpus(*corpus_dirs)
    lines = sorted({normalize_text(c.sentence) for ex in examples for c in ex.commands} - {""})
    refs = sorted(
        {normalize_text(r) for ex in examples for e in ex.entities for r in e.lexical_references} - {""}
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    what = "HuRIC English command sentences, normalised"
    (out_dir / CORPUS_FILE.name).write_text(
        _HEADER.format(what=what) + "\n".join(lines) + "\n", encoding="utf-8"
    )
    what = "object and place names of HuRIC's semantic maps, normalised"
    (out_dir / NAMES_FILE.name).write_text(
        _HEADER.format(what=what) + "\n".join(refs) + "\n", encoding="utf-8"
    )
    return len(lines), len(refs)


def main(argv: Sequence[str] | None = None) -> None:
    """Rebuild the shipped LM corpus and map-name files from HuRIC directories (deterministic)."""
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--corpus", type=Path, nargs="+", required=True, help="HuRIC directories")
    ap.add_argument("--out-dir", type=Path, default=MODELS_DIR)
    args = ap.parse_args(argv)
    n, m = write_corpus_files(args.corpus, out_dir=args.out_dir)
    print(f"wrote {n} sentences and {m} names to {args.out_dir}")


if __name__ == "__main__":
    main()
