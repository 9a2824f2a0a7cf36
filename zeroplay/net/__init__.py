"""The two-headed network (``network.PolicyValueNet``, ``network.NetworkEvaluator`` for the
search) and its checkpoint files (``checkpoint.load_checkpoint``, ``save_checkpoint``,
``resolve_checkpoint`` for shipped names).
"""
