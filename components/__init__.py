"""kegon.components: one package per phenomenon (terrain, atmosphere, stream, spray, cloud) and toys."""
