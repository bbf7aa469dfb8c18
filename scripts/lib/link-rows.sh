# Sourced by scripts/land-run.sh and scripts/refit-prior.sh: puts other runs' evaluation rows
# beside a variant's own, so that one `posegen ablation` table compares them.
#
#   link_other_rows SOURCE_DIR DEST_DIR VARIANT
# links every SOURCE_DIR/*.json but VARIANT's own rows (VARIANT.json, VARIANT-seedN.json) into
# DEST_DIR by relative paths (the links survive a clone; `realpath -s` keeps a linked row a link
# to the link, so a tree that links another tree's rows stays one hop from where they live).
link_other_rows() {
  local source_dir=$1 dest_dir=$2 variant=$3 file base
  mkdir -p "$dest_dir"
  for file in "$source_dir"/*.json; do
    [ -e "$file" ] || continue
    base=$(basename "$file")
    [[ $base == "$variant.json" || $base == "$variant"-seed*.json ]] && continue
    ln -sfn "$(realpath -s --relative-to="$dest_dir" "$file")" "$dest_dir/$base"
  done
}
