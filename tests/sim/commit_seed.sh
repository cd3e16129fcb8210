# Sourced by the studies' ctests (robustness_study.sh, collision_study.sh): sets `seed` to a
# seed no one can tune, derived from the commit under test (the first 12 hex digits of
# HEAD in $1, the source folder), or from the clock outside a git checkout, and `from` to
# where it came from (printed by the caller).
commit_seed() {
  local src=$1 sha
  if sha=$(git -C "$src" rev-parse HEAD 2>/dev/null); then
    seed=$((16#${sha:0:12}))
    from="commit ${sha:0:12}"
  else
    seed=$(date +%s)
    from="the clock (no git checkout)"
  fi
}
