"""What the API, the worker and the CLI share: settings, the design cache, the job store, the executors
and the job runner. No FastAPI, no viser; physics only through ``rpsp``."""

from .config import Settings
from .context import Services, build_services
from .errors import (InvalidInput, JobConflict, JobNotFound, JobNotReady, ServiceError, ServiceUnavailable,
                     TooManyJobs)

__all__ = ["Settings", "Services", "build_services", "ServiceError", "ServiceUnavailable",
           "JobNotFound", "JobNotReady", "JobConflict", "TooManyJobs", "InvalidInput"]
