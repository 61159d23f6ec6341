"""The paper's Tables 1-3 over many orchards (`orchard experiment run|report|plot`): the runs
(`plan`), running them (`execute`) here or on a Ray cluster (`sweep`, `cluster`), Tables 1
and 2 classified from recorded attempts (`classify`), the statistics (`stats`), the tables
(`tables`), the report and the plots (`report`, `plots`). Evaluation code: it reads the
simulator's truth, through the missions' judged reports."""
