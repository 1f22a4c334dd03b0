# The scenario catalog spread over a CI matrix (GitHub Actions syntax), then one merge job.
#
# Each shard job builds cargotwin and runs its share of the catalog:
#   cargotwin batch scenarios/catalog --shard K/N      (file i of the sorted list -> shard i % N + 1)
# and uploads its output folder. The merge job joins the shards' summary.json and junit.xml into one
# (cargotwin merge refuses a missing or repeated shard) and fails when any scenario failed.
# A sweep spreads the same way: write the variants once (cargotwin sweep ... --runs N), then batch
# their folder with --shard.
name: catalog

on: [push, pull_request]

env:
  SHARDS: 4

jobs:
  shard:
    runs-on: ubuntu-latest
    container: debian:12            # scripts/setup.sh installs the dependencies as root
    strategy:
      fail-fast: false              # every shard reports, even when one fails
      matrix:
        shard: [1, 2, 3, 4]         # 1..SHARDS
    steps:
      - uses: actions/checkout@v4
      - name: build
        run: scripts/setup.sh && cmake -S . -B build && cmake --build build -j2 --target cargotwin
      - name: run shard ${{ matrix.shard }}/${{ env.SHARDS }}
        id: batch
        # exit 1 (a scenario failed) is reported by the merge job; keep going so the output is uploaded
        run: |
          set +e
          build/cargotwin batch scenarios/catalog -j2 --shard ${{ matrix.shard }}/${{ env.SHARDS }} --out out/shard-${{ matrix.shard }}
          rc=$?
          echo "rc=$rc" >> "$GITHUB_OUTPUT"
          [ "$rc" -le 1 ]               # 2 (invalid input) or 3 (internal error) fails the job now
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: shard-${{ matrix.shard }}
          path: out/shard-${{ matrix.shard }}

  merge:
    needs: shard
    if: always()
    runs-on: ubuntu-latest
    container: debian:12
    steps:
      - uses: actions/checkout@v4
      - name: build
        run: scripts/setup.sh && cmake -S . -B build && cmake --build build -j2 --target cargotwin
      - uses: actions/download-artifact@v4
        with:
          pattern: shard-*
          path: out               # out/shard-1, out/shard-2, ...
      - name: merge
        run: build/cargotwin merge out/shard-* --out out/merged --junit out/junit.xml
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: catalog-results
          path: |
            out/merged
            out/junit.xml
