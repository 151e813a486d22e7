"""The recurrent-cell sequence benchmark of thesis chapter 2: MNIST, the five tasks, the harness, the report."""
