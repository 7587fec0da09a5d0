"""Pre-trained-style action heads: the language encoder and the CLIPort-style two-stream head.

- :class:`Tokenizer`, :class:`TextEncoder`, :func:`template_instructions` (:mod:`.language`)
- :class:`CLIPortHead`, :class:`CLIPortPolicy` (:mod:`.cliport`)
"""

from .cliport import CLIPortHead, CLIPortPolicy, obs_to_tensor
from .language import TextEncoder, Tokenizer, template_instructions

__all__ = ["CLIPortHead", "CLIPortPolicy", "TextEncoder", "Tokenizer", "obs_to_tensor",
           "template_instructions"]
