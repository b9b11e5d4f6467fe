# Table of contents (Jupyter Book 1.x, sphinx-external-toc).
format: jb-book
root: book/intro
parts:
  - caption: The method
    chapters:
      - file: book/method
      - file: notebooks/critic_capability
      - file: notebooks/bcn_diagnostics
      - file: book/errata
  - caption: The paper's results, reproduced
    chapters:
      - file: notebooks/fig3_ddpg
      - file: notebooks/table1_max_reward
      - file: notebooks/table2_training_time
      - file: notebooks/fig4_td3
      - file: notebooks/fig5_sac
      - file: notebooks/fig6_lambda
      - file: notebooks/fig7_ensemble_dropout
      - file: notebooks/fig8_incremental
      - file: notebooks/scorecard
      - file: notebooks/v1_ablation
  - caption: Running it
    chapters:
      - file: notebooks/performance
      - file: book/reproduce
      - file: notebooks/provenance
      - file: book/status
