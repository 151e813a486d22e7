"""The recurrent-cell sequence benchmark of thesis chapter 2: tasks and harness."""
