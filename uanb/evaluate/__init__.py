"""The evaluation engine: methods, head-by-head decoding, paired resumable runs, summaries.

- :class:`Method` and the presets :func:`greedy`, :func:`ua`, :func:`sparse`, :func:`gaussian`
- :class:`Policy` (protocol), :class:`Decoder`, :class:`HeadChoice`, :func:`run_episode`
- :func:`evaluate` with the "local", "inline" and "ray" executors (:class:`WorkerError` when a
  worker cannot start or dies), :class:`EpisodeStore` (:class:`StoreWarning` for a corrupt line,
  :class:`StoreBusyError` when another run holds the store)
- :func:`summarize`, :func:`paired_difference`, :func:`table_i`, :func:`table_ii`
"""

from .decoding import Decoder, HeadChoice
from .engine import config_id, evaluate
from .executors import WorkerError
from .methods import Method, gaussian, greedy, sparse, ua
from .policy import Policy, run_episode
from .store import EpisodeStore, StoreBusyError, StoreWarning, episode_key
from .summary import binomial_se, bootstrap_mean_interval, paired_difference, summarize, table_i, table_ii

__all__ = [
    "Decoder", "EpisodeStore", "HeadChoice", "Method", "Policy", "StoreBusyError", "StoreWarning",
    "WorkerError", "binomial_se",
    "bootstrap_mean_interval", "config_id", "episode_key", "evaluate", "gaussian", "greedy",
    "paired_difference", "run_episode", "sparse", "summarize", "table_i", "table_ii", "ua",
]
