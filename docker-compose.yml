# docker-compose up --build            API on :8000 (docs at /docs), explorer on :8080
# docker-compose up --scale worker=4   more Celery workers on this host
#
# Configuration comes from the environment. REDIS_URL is set here for the bundled Redis; RPSP_API_TOKEN,
# RPSP_CORS_ORIGINS and the other RPSP_* settings are passed through from the shell (or an .env file next
# to this file) when they are set, and left at the programs' defaults when they are not.
# Redis publishes no port: only the services on this compose network reach it. To add workers on other
# hosts, see "Deployment" in README.md.
#
# Memory is bounded and a job is never evicted: `redis` (job records, results, the Celery queues) has a
# maxmemory with `noeviction` (when full, writes fail and the API answers 503 with Retry-After; nothing is
# dropped), `cache` (design evaluations only) is its own instance with `allkeys-lru` (when full it forgets
# the least recently used evaluations; a miss costs a re-evaluation). Size both to the host.

x-rpsp-service: &rpsp-service
  build: .
  image: rpsp:local
  user: rpsp
  restart: unless-stopped

services:
  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes", "--maxmemory", "1gb", "--maxmemory-policy", "noeviction"]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  cache:
    image: redis:7
    command: ["redis-server", "--save", "", "--appendonly", "no", "--maxmemory", "512mb",
              "--maxmemory-policy", "allkeys-lru"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  api:
    <<: *rpsp-service
    command: ["rpsp", "serve", "--host", "0.0.0.0", "--port", "8000", "--no-explorer"]
    stop_grace_period: 30s  # SIGTERM: uvicorn answers the requests in flight, then exits
    environment:
      - REDIS_URL=redis://redis:6379/0
      - RPSP_CACHE_REDIS_URL=redis://cache:6379/0
      - RPSP_API_TOKEN
      - RPSP_CORS_ORIGINS
    ports:
      - "8000:8000"
    depends_on:
      redis:
        condition: service_healthy
      cache:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 12

  worker:
    <<: *rpsp-service
    command: ["rpsp", "worker", "--concurrency", "2"]
    # SIGTERM starts a warm shutdown: chunks in flight finish (soft limit 45 s, hard 55 s) and optimize jobs
    # are handed back to the queue after their current iteration; give it that long before SIGKILL
    stop_grace_period: 60s
    environment:
      - REDIS_URL=redis://redis:6379/0
      - RPSP_CACHE_REDIS_URL=redis://cache:6379/0
    depends_on:
      redis:
        condition: service_healthy
      cache:
        condition: service_healthy

  explorer:
    <<: *rpsp-service
    command: ["rpsp", "explorer", "--host", "0.0.0.0", "--port", "8080", "--api-url", "http://api:8000"]
    environment:
      - RPSP_API_TOKEN
    ports:
      - "8080:8080"
    depends_on:
      api:
        condition: service_healthy

volumes:
  redis-data:
