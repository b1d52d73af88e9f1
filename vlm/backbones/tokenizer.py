"""The CLIP byte-level BPE tokenizer (used by ViCLIP's text encoder), written for this project.

The merges come from ``bpe_simple_vocab_16e6.txt.gz``, the vocabulary file OpenAI CLIP published and
open_clip ships inside its package. `find_bpe_vocab` locates it *without importing open_clip* (whose
import needs torchvision), so the ViCLIP path works with only torch installed.

Facts implemented (from the CLIP tokenizer's public description):
- text is cleaned (``ftfy.fix_text`` when ftfy is installed, HTML entities unescaped twice,
  whitespace collapsed) and lower-cased;
- split into words by the CLIP pattern (contractions, runs of letters, single digits, runs of other
  non-space characters); without the ``regex`` package the Unicode classes are approximated with
  ``re`` (letters ``[^\\W\\d_]``, digits ``\\d``), which is exact for ASCII text;
- every word's UTF-8 bytes are mapped to printable characters, the last one marked ``</w>``, and the
  48,894 merges applied greedily by rank;
- ids: 256 byte symbols, their 256 ``</w>`` forms, one per merge, then ``<|startoftext|>`` (49406)
  and ``<|endoftext|>`` (49407): 49,408 in all;
- those two literal strings in a prompt are one id each, not BPE-split (open_clip names them
  ``<start_of_text>``/``<end_of_text>``: ``special_tokens=OPEN_CLIP_SPECIALS``);
- a sequence is ``[sot] + ids + [eot]``, truncated to the context (the last kept id becomes eot) and
  zero-padded; the text encoder pools at the eot position (the sequence's largest id).
"""

from __future__ import annotations

import gzip
import html
import importlib.util
import os
from collections.abc import Iterable, Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np

try:  # the `regex` module gives the exact Unicode classes of the CLIP pattern
    import regex as _re

    _WORD_PATTERN = r"'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+"
except ImportError:  # pragma: no cover - exercised only where regex is missing
    import re as _re  # type: ignore[no-redef]

    _WORD_PATTERN = r"'s|'t|'re|'ve|'m|'ll|'d|[^\W\d_]+|\d|(?:[^\s\w]|_)+"

BPE_FILENAME = "bpe_simple_vocab_16e6.txt.gz"
N_MERGES = 49152 - 256 - 2
"""Merges used by CLIP: the file's lines 1..48894 (line 0 is a version header)."""
VOCAB_SIZE = 49408
SOT, EOT = "<|startoftext|>", "<|endoftext|>"
OPEN_CLIP_SPECIALS = ("<start_of_text>", "<end_of_text>")
"""open_clip's names for the same two ids (OpenAI CLIP's and InternVideo's are `SOT`, `EOT`)."""


def find_bpe_vocab() -> Path | None:
    """The packaged vocabulary file: ``$MVR_HARNESS_CLIP_BPE``, else open_clip's copy (found, not imported)."""
    env = os.environ.get("MVR_HARNESS_CLIP_BPE")
    if env and Path(env).is_file():
        return Path(env)
    try:
        spec = importlib.util.find_spec("open_clip")  # finds the package folder without executing it
    except (ImportError, ValueError):
        spec = None
    for loc in (spec.submodule_search_locations or []) if spec else []:
        p = Path(loc) / BPE_FILENAME
        if p.is_file():
            return p
    return None


def bytes_to_unicode() -> dict[int, str]:
    """Map every byte to a printable character: printable Latin-1 bytes to themselves, the rest to 256+n.

    The order matters (it fixes the first 512 ids): the printable bytes come first, in byte order, then
    the others, in byte order.
    """
    keep = [*range(ord("!"), ord("~") + 1), *range(ord("¡"), ord("¬") + 1), *range(ord("®"), ord("ÿ") + 1)]
    table = {b: chr(b) for b in keep}
    others = [b for b in range(256) if b not in table]
    table.update({b: chr(256 + n) for n, b in enumerate(others)})
    return table


def clean_text(text: str) -> str:
    """CLIP's cleaning: fix mojibake (if ftfy is installed), unescape HTML twice, collapse spaces, lower-case."""
    try:
        import ftfy

        text = ftfy.fix_text(text)
    except ImportError:  # pragma: no cover - ftfy is optional
        pass
    text = html.unescape(html.unescape(text)).strip()
    return " ".join(text.split()).lower()


class ClipBPETokenizer:
    """Byte-level BPE over CLIP's merges; ``tokenize`` pads/truncates to a fixed context (32 for ViCLIP)."""

    def __init__(self, vocab_path: str | Path | None = None, context_length: int = 77,
                 special_tokens: tuple[str, str] = (SOT, EOT)) -> None:
        path = Path(vocab_path) if vocab_path is not None else find_bpe_vocab()
        if path is None or not path.is_file():
            raise FileNotFoundError(
                f"CLIP BPE vocabulary {BPE_FILENAME} not found (looked at $MVR_HARNESS_CLIP_BPE and inside the "
                "open_clip package). Install open-clip-torch (`pip install --no-deps open-clip-torch`) or run "
                "`harness weights fetch clip-bpe-vocab`."
            )
        self.vocab_path = path
        self.context_length = context_length
        lines = gzip.open(path).read().decode("utf-8").split("\n")
        merges = [tuple(line.split()) for line in lines[1 : N_MERGES + 1]]
        if len(merges) != N_MERGES or any(len(m) != 2 for m in merges):
            raise ValueError(f"{path}: expected {N_MERGES} two-symbol merges after the header line")
        self.byte_encoder = bytes_to_unicode()
        self.byte_decoder = {v: k for k, v in self.byte_encoder.items()}
        symbols = list(self.byte_encoder.values())
        self.special_tokens = tuple(special_tokens)
        vocab = symbols + [s + "</w>" for s in symbols] + ["".join(m) for m in merges] + list(self.special_tokens)
        self.encoder = {tok: i for i, tok in enumerate(vocab)}
        self.decoder = dict(enumerate(vocab))
        self.ranks = {m: i for i, m in enumerate(merges)}
        self.sot_id, self.eot_id = (self.encoder[t] for t in self.special_tokens)
        specials = "|".join(_re.escape(t) for t in self.special_tokens)
        self._pattern = _re.compile(f"{specials}|{_WORD_PATTERN}", _re.IGNORECASE)
        self._bpe = lru_cache(maxsize=65536)(self._bpe_uncached)

    @property
    def vocab_size(self) -> int:
        return len(self.encoder)

    def _bpe_uncached(self, word: str) -> tuple[str, ...]:
        parts = list(word[:-1]) + [word[-1] + "</w>"]
        while len(parts) > 1:
            pairs = {(parts[i], parts[i + 1]) for i in range(len(parts) - 1)}
            best = min(pairs, key=lambda p: self.ranks.get(p, N_MERGES + 1))
            if best not in self.ranks:
                break
            merged: list[str] = []
            i = 0
            while i < len(parts):
                if i < len(parts) - 1 and (parts[i], parts[i + 1]) == best:
                    merged.append(parts[i] + parts[i + 1])
                    i += 2
                else:
                    merged.append(parts[i])
                    i += 1
            parts = merged
        return tuple(parts)

    def encode(self, text: str) -> list[int]:
        """BPE ids of a text, without start/end tokens."""
        ids: list[int] = []
        for word in self._pattern.findall(clean_text(text)):
            if word in self.special_tokens:  # the official cache maps the literal special tokens to their ids
                ids.append(self.encoder[word])
                continue
            mapped = "".join(self.byte_encoder[b] for b in word.encode("utf-8"))
            ids.extend(self.encoder[p] for p in self._bpe(mapped))
        return ids

    def decode(self, ids: Iterable[int]) -> str:
        """Text of ids (special and padding ids dropped); word ends become spaces."""
        text = "".join(self.decoder[int(i)] for i in ids if int(i) not in (0, self.sot_id, self.eot_id))
        words = [bytearray(self.byte_decoder[c] for c in w).decode("utf-8", "replace") for w in text.split("</w>")]
        return " ".join(w for w in words if w)

    def tokenize(self, texts: str | Sequence[str], context_length: int | None = None) -> np.ndarray:
        """int64[N, context]: ``[sot] + ids + [eot]``, cut to the context (last id set to eot), zero-padded."""
        n_ctx = self.context_length if context_length is None else context_length
        if isinstance(texts, str):
            texts = [texts]
        out = np.zeros((len(texts), n_ctx), dtype=np.int64)
        for row, text in enumerate(texts):
            ids = [self.sot_id, *self.encode(text), self.eot_id]
            if len(ids) > n_ctx:
                ids = ids[:n_ctx]
                ids[-1] = self.eot_id
            out[row, : len(ids)] = ids
        return out

    def __call__(self, texts: str | Sequence[str], context_length: int | None = None) -> np.ndarray:
        return self.tokenize(texts, context_length)
