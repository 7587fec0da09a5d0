"""Instruction templates live on the Ravens-style task classes; the tokenizers are built from them.

* every template of every task class, filled with every combination of its slot values, is
  tokenized without ``<unk>``;
* the instructions a task really gives (a few seeds of every split kind) match one of its own
  templates, with each slot filled by one of its declared values;
* the CLIPort-style family's vocabulary (from its training tasks' templates) is exactly the
  one the committed checkpoints were trained with.
"""

from __future__ import annotations

import itertools
import json
import re

import pytest

torch = pytest.importorskip("torch")

from uanb.heads import pretrained  # noqa: E402
from uanb.heads.cliport import TRAIN_TASKS, CLIPortHead  # noqa: E402
from uanb.heads.language import UNK, Tokenizer, task_classes, template_instructions, templates  # noqa: E402
from uanb.sim import registry, splits  # noqa: E402

RAVENS = registry.task_names("ravens")
CLASSES = task_classes()
SEEDS = (0, 1, 2, splits.seeds("test", 1)[0])


def _pattern(cls) -> re.Pattern[str]:
    """One regex matching any filling of any of ``cls``'s templates with its slot values."""
    alternatives = []
    for k, (template, slots) in enumerate(cls.templates):
        out, used, pos = "", set(), 0
        for m in re.finditer(r"\{(\w+)\}", template):
            out += re.escape(template[pos:m.start()])
            slot = m.group(1)
            assert slot in slots, (cls.__name__, template, slot)
            if slot in used:  # a slot named twice takes the same value twice
                out += f"(?P={slot}{k})"
            else:
                values = "|".join(re.escape(v) for v in sorted(cls.slot_values[slot], key=len, reverse=True))
                out += f"(?P<{slot}{k}>{values})"
                used.add(slot)
            pos = m.end()
        out += re.escape(template[pos:])
        assert used == set(slots), (cls.__name__, template, slots)
        alternatives.append(f"(?:{out})")
    return re.compile("|".join(alternatives))


def test_every_ravens_task_class_declares_templates_slot_values_and_a_done_text():
    assert {type(registry.make_task(n)) for n in RAVENS} == set(CLASSES)
    for cls in CLASSES:
        assert cls.templates, cls.__name__
        assert cls.done_text and cls.done_text != "done.", cls.__name__
        for template, slots in cls.templates:
            assert set(re.findall(r"\{(\w+)\}", template)) == set(slots), (cls.__name__, template)
            for slot in slots:
                assert cls.slot_values[slot], (cls.__name__, slot)


@pytest.mark.parametrize("tasks", [None, TRAIN_TASKS], ids=["all-ravens", "cliport-family"])
def test_every_filled_template_tokenizes_without_unknown_words(tasks):
    tok = Tokenizer(tasks=tasks)
    for cls in task_classes(tasks):
        sentences = [cls.done_text]
        for template, slots in cls.templates:
            for combo in itertools.product(*(cls.slot_values[s] for s in slots)):
                sentences.append(template.format(**dict(zip(slots, combo))))
        for s in sentences:
            ids = tok.encode(s)
            assert tok.unk_id not in ids, (cls.__name__, s)
            assert tok.decode(ids) == s.lower()
    assert tok.decode(tok.encode("put the chartreuse block")) == f"put the {UNK} block"


@pytest.mark.parametrize("name", RAVENS)
def test_generated_instructions_match_one_of_their_own_task_templates(name):
    env = registry.make(name, render=False)
    try:
        cls = type(env.task)
        pattern = _pattern(cls)
        said = set()
        for seed in SEEDS:
            env.reset(seed=seed)
            goals = [g.instruction for g in env.task.goals]
            assert goals and env.task.instruction() == goals[0]
            said.update(goals)
        for text in said:
            assert pattern.fullmatch(text), (name, text)
        assert env.task.done_text == cls.done_text
    finally:
        env.close()
    other = [c for c in CLASSES if not set(c.templates) & set(cls.templates)]
    for text in said:  # no other task's templates produce this task's instructions
        assert not any(_pattern(c).fullmatch(text) for c in other), (name, text)


def test_cliport_family_vocabulary_equals_the_committed_checkpoints_vocabulary():
    family = Tokenizer(tasks=TRAIN_TASKS).vocab
    assert CLIPortHead().tokenizer.vocab == family
    paths = sorted(pretrained.weights_dir().glob("*.json"))
    infos = {path: json.loads(path.read_text(encoding="utf-8")) for path in paths}
    files = [path for path, info in infos.items() if info.get("family", "cliport") == "cliport"]
    assert files
    for path in files:  # the CLIPort-style weights (the keyframe heads' vocabularies are their own)
        info = infos[path]
        assert tuple(info["config"]["tasks"]) == TRAIN_TASKS, path.name
        assert list(family) == list(info["vocabulary"]), path.name
    assert list(pretrained.load_cliport().tokenizer.vocab) == list(family)


def test_vocabulary_builder_takes_ravens_task_names_only():
    assert set(templates(TRAIN_TASKS)) == {t for c in CLASSES for t in c.templates}
    assert len(template_instructions(TRAIN_TASKS)) == len(set(template_instructions(TRAIN_TASKS)))
    rlbench = registry.task_names("rlbench")
    assert rlbench
    with pytest.raises(ValueError, match="not a registered Ravens-style task"):
        Tokenizer(tasks=[rlbench[0]])
    with pytest.raises(TypeError):
        Tokenizer(tasks=TRAIN_TASKS[0])
    with pytest.raises(ValueError):
        Tokenizer(sentences=["a b"], tasks=TRAIN_TASKS)
