# Monte Carlo control, the paper's Eq. 8: Q(s, b) = average of the returns after (s, b),
# Q starting at 0, incremental means. Epsilon-greedy with random tie-breaking.
name: monte_carlo
first_visit: false          # false: every-visit (default); true: first-visit
gamma: 1.0                  # per tick; returns discount by each macro's ticks (gamma^tau)
step_size: null             # null: the plain average (Eq. 8); alpha in (0, 1]: step max(alpha, 1/N)
initial_q: 0.0              # Q before any return (the paper: 0)
epsilon_start: 0.3
epsilon_end: 0.0
epsilon_decay_episodes: 6000
epsilon_schedule: linear    # constant | linear | exponential
exploration: epsilon_greedy  # epsilon_greedy (every decision) | one_state_per_episode
ucb_c: 0.0                  # > 0: choose by UCB1, Q + ucb_c sqrt(ln N(s) / N(s,b)), untried first
