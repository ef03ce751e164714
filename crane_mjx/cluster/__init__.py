"""Grids of training runs and their studies as Ray tasks (``python -m crane_mjx.grid``).

``spec`` reads and checks a grid file and expands it into runs (no Ray, no JAX compilation); ``tasks`` is
what one task does on a worker (one ``crane_mjx.train`` or ``crane_mjx.evaluate`` process, resumed where an
earlier attempt stopped); ``summary`` builds the grid's table from the run folders; ``runner`` is the only
module that imports Ray: it starts or joins the cluster, submits the tasks and reports progress.
"""
