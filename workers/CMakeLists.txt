# workers
