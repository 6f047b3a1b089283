"""Stage 1, the scene: homework scene text in, the scene model out.

``parser.parse_file`` reads the format (docs/scene-format.md) into ``model.Scene`` or raises
``errors.SceneError`` (``FILE:LINE: message``, the native parser's exact line); ``procedural``
writes large generated scenes in the same format.
"""
