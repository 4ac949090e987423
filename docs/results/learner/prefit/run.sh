# Critic pre-fitting at the standard budget (fixed layout 0), 3 training seeds per variant, 20 FM test episodes.
# Run from this folder with lere installed; writes runs/ and cmp/ (comparison.* here are its output).
set -e
for s in 0 1 2; do for v in base prefit; do
  lere train --config $v.toml --reward lere_opt --motion fm --episodes 30 --seed $s --out runs/$v-s$s --no-progress --threads 1
done; done
python -m lere.experiments.compare --config base.toml --run base=runs/base-s0 --run base=runs/base-s1 --run base=runs/base-s2 \
  --run prefit=runs/prefit-s0 --run prefit=runs/prefit-s1 --run prefit=runs/prefit-s2 --baseline kmeans-ppa --motion fm \
  --test-seed 10000 --reference base --out cmp
