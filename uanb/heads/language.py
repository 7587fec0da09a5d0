"""The language side of the CLIPort-style head: a word-level tokenizer and a small text encoder.

CLIPort encodes the instruction with CLIP's frozen text transformer. CLIP's weights cannot be
loaded offline here, so the kit's text encoder is trained from scratch with the head: a
word embedding and a one-layer GRU whose final hidden state is the sentence vector (d = 64 by
default). Its vocabulary is closed and small, built from the instruction templates of a
head family's training tasks: each Ravens-style task class (:mod:`uanb.sim.tasks`) declares
its ``templates`` (template, slot names), the ``slot_values`` each slot takes (colours, kit
shapes, household objects, pad and rod names) and its ``done_text``, and builds its own
instructions from them, so the two cannot drift apart. A word outside the vocabulary maps to
an explicit ``<unk>`` token; ``<pad>`` (id 0) pads a batch to its longest instruction.

Tokenization lower-cases and splits on words and single punctuation marks
(``"done stacking block pyramid."`` → ``done stacking block pyramid .``); :meth:`Tokenizer.decode`
re-attaches the punctuation, so ``decode(encode(s)) == s.lower()`` for every template sentence.
Everything is deterministic: the vocabulary is sorted, and weights come from a seeded generator.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterable, Sequence

import torch
from torch import nn

PAD, UNK = "<pad>", "<unk>"
_TOKEN = re.compile(r"[a-z0-9]+|[^\sa-z0-9]")


def task_classes(tasks: Iterable[str] | None = None) -> tuple[type, ...]:
    """The task classes behind registered Ravens-style task names (default: all of them), deduplicated.

    An RLBench-style name (or any task without instruction templates) is refused: its
    instructions come from another vocabulary.
    """
    from ..sim.registry import make_task, task_names

    if isinstance(tasks, str):
        raise TypeError(f"tasks must be a collection of task names, got the string {tasks!r}")
    ravens = task_names("ravens")
    classes: list[type] = []
    for name in (ravens if tasks is None else tasks):
        if name not in ravens:
            raise ValueError(f"{name!r} is not a registered Ravens-style task; those are: {', '.join(ravens)}")
        cls = type(make_task(name))
        if not cls.templates:
            raise ValueError(f"task {name!r} declares no instruction templates")
        if cls not in classes:
            classes.append(cls)
    return tuple(classes)


def templates(tasks: Iterable[str] | None = None) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """(template, slot names) of every instruction of ``tasks``, as their task classes declare them."""
    return tuple(dict.fromkeys(t for cls in task_classes(tasks) for t in cls.templates))


def done_texts(tasks: Iterable[str] | None = None) -> tuple[str, ...]:
    """What each of ``tasks`` says once every goal is done."""
    return tuple(sorted({cls.done_text for cls in task_classes(tasks)}))


def template_instructions(tasks: Iterable[str] | None = None) -> list[str]:
    """Every instruction the templates of ``tasks`` can produce (all slot fillings), plus the done texts.

    ``tasks``: registered Ravens-style task names (default: every one); each template is
    filled with the slot values of the task class that declares it.
    """
    classes = task_classes(tasks)
    out: list[str] = []
    for cls in classes:
        for template, slots in cls.templates:
            for combo in itertools.product(*(cls.slot_values[s] for s in slots)):
                out.append(template.format(**dict(zip(slots, combo))))
    out.extend(sorted({cls.done_text for cls in classes}))
    return out


def tokenize(text: str) -> list[str]:
    """Lower-cased words and single punctuation marks."""
    return _TOKEN.findall(text.lower())


class Tokenizer:
    """Word-level tokenizer over a closed vocabulary; id 0 = ``<pad>``, id 1 = ``<unk>``."""

    def __init__(self, sentences: Iterable[str] | None = None, tasks: Iterable[str] | None = None) -> None:
        """The vocabulary of ``sentences``, or else of the templates of ``tasks`` (task names;
        default every Ravens-style task); a head family passes its own training tasks."""
        if sentences is not None and tasks is not None:
            raise ValueError("give sentences or tasks, not both")
        words = set()
        for s in (template_instructions(tasks) if sentences is None else sentences):
            words.update(tokenize(s))
        self.vocab: tuple[str, ...] = (PAD, UNK, *sorted(words))
        self.index = {w: i for i, w in enumerate(self.vocab)}
        self.pad_id, self.unk_id = 0, 1

    def __len__(self) -> int:
        return len(self.vocab)

    def encode(self, text: str) -> list[int]:
        """Token ids of ``text`` (unknown words → ``unk_id``)."""
        return [self.index.get(w, self.unk_id) for w in tokenize(text)]

    def decode(self, ids: Iterable[int]) -> str:
        """The text of ``ids`` without padding; punctuation re-attached to the previous word."""
        text = ""
        for i in ids:
            if int(i) == self.pad_id:
                continue
            word = self.vocab[int(i)]
            glue = "" if (not text or not word[0].isalnum() and word != UNK) else " "
            text += glue + word
        return text

    def unknown(self, text: str) -> list[str]:
        """The words of ``text`` outside the vocabulary."""
        return [w for w in tokenize(text) if w not in self.index]

    def batch(self, texts: Sequence[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """(ids (B, L) int64 padded with 0, lengths (B,) int64); an empty text gets one ``<unk>``."""
        seqs = [self.encode(t) or [self.unk_id] for t in texts]
        width = max(len(s) for s in seqs)
        ids = torch.zeros((len(seqs), width), dtype=torch.int64)
        for b, s in enumerate(seqs):
            ids[b, :len(s)] = torch.tensor(s, dtype=torch.int64)
        return ids, torch.tensor([len(s) for s in seqs], dtype=torch.int64)


#: the sentence encoders :class:`TextEncoder` offers
ENCODERS: tuple[str, ...] = ("gru", "bigru")


class TextEncoder(nn.Module):
    """Word embedding + one-layer GRU → a ``dim``-dimensional sentence vector.

    ``kind="gru"``: the forward GRU's hidden state after the last real token. It is the
    weaker choice: the state after a long instruction keeps its end ("… on the lightest brown
    block") and loses its start ("put the red block …"), the very word that names what to
    pick. ``kind="bigru"``: a bidirectional GRU with ``dim // 2`` units per direction; the
    vector is the forward state after the last token joined with the backward state after the
    first one, so both ends of the sentence reach it. Sequences are packed, so padding never
    changes a sentence's vector.
    """

    def __init__(self, vocab_size: int, dim: int = 64, embed_dim: int = 64, kind: str = "gru") -> None:
        super().__init__()
        if kind not in ENCODERS:
            raise ValueError(f"kind must be one of {ENCODERS}, got {kind!r}")
        if kind == "bigru" and dim % 2:
            raise ValueError(f"a bidirectional encoder needs an even dim, got {dim}")
        self.dim, self.kind = dim, kind
        self.embed = nn.Embedding(vocab_size, embed_dim, padding_idx=0)
        if kind == "gru":
            self.gru = nn.GRU(embed_dim, dim, num_layers=1, batch_first=True)
        else:
            self.gru = nn.GRU(embed_dim, dim // 2, num_layers=1, batch_first=True, bidirectional=True)

    def forward(self, ids: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """(B, L) ids and (B,) lengths → (B, dim) float32 sentence vectors."""
        if self.kind == "gru":
            out, _ = self.gru(self.embed(ids))
            last = (lengths.to(out.device) - 1).clamp(min=0)
            return out[torch.arange(out.shape[0], device=out.device), last].float()
        packed = nn.utils.rnn.pack_padded_sequence(self.embed(ids), lengths.clamp(min=1).cpu(),
                                                   batch_first=True, enforce_sorted=False)
        _, h = self.gru(packed)  # (2, B, dim // 2): forward after the last token, backward after the first
        return torch.cat([h[0], h[1]], dim=1).float()
