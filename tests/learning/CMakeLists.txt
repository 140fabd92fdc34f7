# Unit tests of the learning library, one executable per unit.
dempref_add_test(learning_answer_model_test SOURCES answer_model_test.cpp LIBS dempref::learning LABELS learning)
dempref_add_test(learning_posterior_test SOURCES posterior_test.cpp LIBS dempref::learning LABELS learning)
dempref_add_test(learning_sampler_test SOURCES sampler_test.cpp LIBS dempref::learning LABELS learning)
dempref_add_test(learning_posterior_summary_test SOURCES posterior_summary_test.cpp LIBS dempref::learning LABELS learning)
dempref_add_test(learning_query_objective_test SOURCES query_objective_test.cpp LIBS dempref::learning LABELS learning)
dempref_add_test(learning_simulated_human_test SOURCES simulated_human_test.cpp LIBS dempref::learning LABELS learning)
dempref_add_test(learning_vector_math_test SOURCES vector_math_test.cpp LIBS dempref::learning LABELS learning)
dempref_add_test(learning_weak_answers_test SOURCES weak_answers_test.cpp LIBS dempref::learning LABELS learning)
