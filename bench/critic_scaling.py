"""Critic RPG against IPO as n grows (BENCHMARKS.md, "model-free RPG from a learned critic"): samples to 1e-2, final errors, seconds."""
import time, lqc, json
def first(r, lv):
    for s, e in zip(r.samples[1:], r.normalized_errors[1:]):
        if e <= lv: return float(s)
    return None
out = []
for n, k in [(5, 3), (10, 5), (20, 10)]:
    p = lqc.generate(n, k, seed=1)
    t = time.time(); ipo = p.model_free("ipo", seed=1); ti = time.time() - t
    t = time.time(); cr = p.model_free("rpg", seed=1, gradient="critic"); tc = time.time() - t
    ex = p.train("rpg", iterations=3000, tolerance=1e-3)
    ex_it = next((i for i, e in enumerate(ex.normalized_errors) if e <= 1e-2), None)
    row = dict(n=n, k=k, ipo_final=float(ipo.normalized_errors[-1]), ipo_1e2=first(ipo, 1e-2), ipo_s=ti,
               critic_final=float(cr.normalized_errors[-1]), critic_1e2=first(cr, 1e-2), critic_1e3=first(cr, 1e-3), critic_s=tc,
               exact_rpg_iterations_to_1e2=ex_it)
    print(json.dumps(row), flush=True)
