"""The mvgformer checkpoint format's constants, shared by the checkpoint code of the tasks and
the import of the published weights (:mod:`mvgformer.model.official`)."""

FORMAT_VERSION = 1
KEY = "mvgformer"  # the checkpoint entry holding the format version and the run config
