"""Policy export (torch side): a trained policy's actor -> one self-contained ONNX file + manifest.

    source.py       what an export starts from (a run folder, a checkpoint, or a fresh in-memory model)
    actor_graph.py  the actor as one torch module with the SPEC §13 interface (normalisation and the
                    episode-start mask inside, the action clamped, pass-through state for non-recurrent variants)
    parity.py       the torch-vs-onnxruntime parity check (1000 steps with resets, max |Δaction| <= 1e-5)
    onnx_export.py  trace, metadata, onnx.checker, the runtime's loader, parity; then, only then, the files

The reader of the files is ``mhhtof.runtime.onnx_policy`` (torch-free); the metadata keys are
``mhhtof.runtime.policy_metadata``'s, the manifest ``mhhtof.runtime.model_manifest``'s.
"""
