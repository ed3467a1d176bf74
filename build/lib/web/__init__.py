"""Static files of the status page (served by the server at ``/`` and ``/static``)."""
