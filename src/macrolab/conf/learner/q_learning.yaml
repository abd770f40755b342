# SMDP Q-learning over macros: Q(s,b) += alpha [R + gamma^tau max_b' Q(s',b') - Q(s,b)],
# R the reward discounted over the macro's tau ticks.
name: q_learning
alpha: 0.1
gamma: 0.999                # per tick (0.999^50 = 0.95 per second)
initial_q: 0.0              # Q before any update
epsilon_start: 0.3
epsilon_end: 0.0
epsilon_decay_episodes: 6000
epsilon_schedule: linear    # constant | linear | exponential
exploration: epsilon_greedy  # epsilon_greedy (every decision) | one_state_per_episode
ucb_c: 0.0                  # > 0: choose by UCB1, Q + ucb_c sqrt(ln N(s) / N(s,b)), untried first
