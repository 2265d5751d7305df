# Example study (format: docs/study.md): model demonstrations on the exp2 grid, 2 x 2 between participants:
# the demonstrator is the showing or the doing model (condition labels "show" / "do" of the demonstrations),
# and participants are told the demonstrator is showing them or just doing the task. After each
# demonstration they judge each colour safe or dangerous with a confidence 0-100, as in the public data
# of the paper's follow-up experiments.
#
#   pedirl study serve exp2-show-do      # http://127.0.0.1:8000/ ; data in ./exp2-show-do-data/
#   pedirl study report exp2-show-do
name: exp2-show-do
title: Learning from a demonstration
demonstrations: exp2-show-do-demonstrations.jsonl
consent: |
  This is an example consent text. You are invited to take part in a short study about how people learn
  from watching someone move through a grid of coloured tiles. It takes about five minutes. Your answers
  are stored without your name, and you may stop at any time by closing the page.

  Replace this text with your institution's approved consent form before running a study with people.
instructions: |
  In each round you will watch someone walk from the start to the yellow goal tile on a grid of coloured
  tiles. Each colour is either safe or dangerous (walking on a dangerous tile costs points). The person
  watched knew which colours are dangerous.

  Press Play to watch (you may replay it as often as you like), then say for each colour whether you think
  it is safe or dangerous, and how confident you are.
question: feature
features: [orange, purple, cyan]
conditions:
  show-told-showing:
    told: showing
    demonstrations: [show]
    instructions: The person you are watching is showing you which colours are safe and which are dangerous.
  show-told-doing:
    told: doing
    demonstrations: [show]
    instructions: The person you are watching is just doing the task, walking to the goal.
  do-told-showing:
    told: showing
    demonstrations: [do]
    instructions: The person you are watching is showing you which colours are safe and which are dangerous.
  do-told-doing:
    told: doing
    demonstrations: [do]
    instructions: The person you are watching is just doing the task, walking to the goal.
trials_per_participant: 4
step_ms: 500
require_play: true
seed: 2016
finish: Thank you for taking part. Please copy the code below into the recruitment site to finish.
